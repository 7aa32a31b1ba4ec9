"""
Fuzzing (issue 9): random YAML documents and mutated paper scenarios into ``load_scenario``.

Whatever the file holds, ``load_scenario`` returns a :class:`Scenario` or raises
:class:`~sea_adrc_ros.core.errors.InputError` naming the file: never another type, never a
run larger than ``MAX_STEPS``.
"""
import os
from pathlib import Path
import tempfile

from _fuzz_settings import fuzz_settings
from hypothesis import given, strategies as st
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import load_scenario, MAX_STEPS, SCENARIO_KEYS
import yaml

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / 'config' / 'scenarios').glob('*.yaml'))

# YAML values: scalars of every kind YAML reads, and lists and mappings of them
SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 20, 10 ** 20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
                    st.sampled_from(['ladrc', 'force', 'position', 'step', 'sine', '1e12',
                                     '.inf', 'nan', '', '~', 'eso_form']))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.one_of(st.sampled_from(sorted(SCENARIO_KEYS)), st.text(max_size=8)),
                    inner, max_size=4)), max_leaves=12)


def load_text(text):
    """Write ``text`` to a file and load it; return the scenario or the InputError."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'case.yaml')
        with open(path, 'w', encoding='utf-8', errors='surrogateescape') as stream:
            stream.write(text)
        try:
            scenario = load_scenario(path)
        except InputError as error:
            assert path in str(error) and '\n' not in str(error).strip()
            return error
    assert scenario.steps <= MAX_STEPS
    return scenario


@fuzz_settings(80)
@given(VALUES)
def test_random_yaml_documents(document):
    load_text(yaml.safe_dump(document))


@fuzz_settings(60)
@given(st.text(max_size=200))
def test_random_text(text):
    load_text(text)


@pytest.fixture(scope='module')
def paper_cases():
    """Return the paper scenarios as parsed mappings."""
    return [yaml.safe_load(path.read_text()) for path in SCENARIOS]


@fuzz_settings(80)
@given(st.data())
def test_paper_scenarios_with_one_value_replaced(paper_cases, data):
    case = dict(data.draw(st.sampled_from(paper_cases)))
    key = data.draw(st.sampled_from(sorted(SCENARIO_KEYS)))
    if isinstance(case.get(key), dict) and data.draw(st.booleans()):
        inner = dict(case[key])   # replace (or add) one setting inside a section
        inner[data.draw(st.sampled_from(sorted(inner) + ['obsrver_bandwidth']))] = \
            data.draw(VALUES)
        case[key] = inner
    else:
        case[key] = data.draw(VALUES)
    load_text(yaml.safe_dump(case))
