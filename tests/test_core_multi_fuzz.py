"""
Fuzzing K-actuator scenario files (issue 12, in the manner of issue 9's scenario fuzzing).

Whatever a K-actuator file holds, ``load_multi_scenario`` returns a ``MultiScenario`` or
raises one :class:`~sea_adrc_ros.core.errors.InputError` line naming the file: never another
type, never a run larger than ``MAX_STEPS``, never two actuators with one name.
"""
import os
from pathlib import Path
import tempfile

from _fuzz_settings import fuzz_settings
from hypothesis import given, strategies as st
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.scenario import (ACTUATOR_KEYS, load_multi_scenario, MAX_STEPS,
                                        MULTI_SCENARIO_KEYS)
from sea_adrc_ros.core.settings import ACTUATOR_NAME
import yaml

LEG = Path(__file__).resolve().parents[1] / 'config' / 'scenarios' / 'leg_three_actuators.yaml'

SCALARS = st.one_of(st.none(), st.booleans(), st.integers(-10 ** 20, 10 ** 20),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=10),
                    st.sampled_from(['hip', 'knee', 'force', 'position', 'ladrc', 'gpio',
                                     'open_loop', '1e12', '.inf', '', 'a b', '_x']))
VALUES = st.recursive(SCALARS, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.one_of(st.sampled_from(sorted(ACTUATOR_KEYS)), st.text(max_size=6)),
                    inner, max_size=4)), max_leaves=10)


def load_text(text):
    """Write ``text`` to a file and load it; return the scenario or the InputError."""
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, 'leg.yaml')
        with open(path, 'w', encoding='utf-8', errors='surrogateescape') as stream:
            stream.write(text)
        try:
            multi = load_multi_scenario(path)
        except InputError as error:
            assert str(error).startswith(f'{path}: ') and '\n' not in str(error).strip()
            return error
    assert multi.steps <= MAX_STEPS and multi.actuators
    assert len(set(multi.names)) == len(multi.names)
    assert all(ACTUATOR_NAME.fullmatch(name) for name in multi.names)
    return multi


@fuzz_settings(60)
@given(st.data())
def test_the_leg_with_one_value_replaced(data):
    case = yaml.safe_load(LEG.read_text())
    if data.draw(st.booleans()):                       # inside one actuator block
        blocks = [dict(b) for b in case['actuators']]
        block = blocks[data.draw(st.integers(0, len(blocks) - 1))]
        block[data.draw(st.sampled_from(sorted(ACTUATOR_KEYS) + ['rate', 'controllers',
                                                                 'variamt']))] = \
            data.draw(VALUES)
        case['actuators'] = blocks
    else:
        case[data.draw(st.sampled_from(sorted(MULTI_SCENARIO_KEYS) + ['mode']))] = \
            data.draw(VALUES)
    load_text(yaml.safe_dump(case))


@fuzz_settings(40)
@given(st.lists(VALUES, max_size=4))
def test_random_actuator_lists(blocks):
    load_text(yaml.safe_dump({'name': 'x', 'duration': 0.01, 'actuators': blocks}))


@fuzz_settings(30)
@given(st.text(max_size=200))
def test_random_text(text):
    load_text(text)
