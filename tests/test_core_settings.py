"""Core (no ROS): the one parameter table, its ranges against validation, the docs tables."""
from dataclasses import fields
import math
from pathlib import Path

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.settings import (CONTROLLER_SETTINGS, MODEL_PREFIX, NODE_SETTINGS,
                                        PLANT_SETTINGS, POSITIVE_MINIMUM, RECORDER_SETTINGS,
                                        render_docs, REPLAY_SETTINGS, SETPOINT_SETTINGS,
                                        setting, SettingError, VARIANTS)

ROOT = Path(__file__).resolve().parents[1]
DESIGN = [s for s in CONTROLLER_SETTINGS if not s.field.startswith(MODEL_PREFIX)]
MODEL = [s for s in CONTROLLER_SETTINGS if s.field.startswith(MODEL_PREFIX)]


def test_the_table_covers_every_controller_config_field_once():
    config_fields = {f.name for f in fields(ControllerConfig)} - {'model'}
    assert {s.field for s in DESIGN} == config_fields
    assert [s.field[len(MODEL_PREFIX):] for s in MODEL] == list(SEA_FIELDS)
    names = [s.name for s in CONTROLLER_SETTINGS + NODE_SETTINGS]
    assert len(names) == len(set(names))


@pytest.mark.parametrize('mode', sorted(VARIANTS))
def test_the_defaults_are_the_paper_configuration(mode):
    default = ControllerConfig.default(mode)
    for s in DESIGN:
        if s.name != 'mode':                      # the node's default mode is force
            assert s.default_for(mode) == getattr(default, s.field), s.name
    for s in MODEL:
        assert s.default_for(mode) == getattr(SeaParameters(), s.field[len(MODEL_PREFIX):])


def _config(**changes):
    """Return a force config whose bandwidths are far below any Nyquist limit tested."""
    base = {'rate': 100000.0, 'observer_bandwidth': 1.0, 'control_bandwidth': 1.0,
            'feedforward_cutoff': 1.0, 'q_filter_cutoff': 1.0}
    base.update(changes)
    return ControllerConfig.default('force', **base)


@pytest.mark.parametrize('entry', [s for s in DESIGN if s.kind == 'float'],
                         ids=lambda s: s.name)
def test_descriptor_ranges_agree_with_validation(entry):
    """A value at either end of the descriptor range validates; one just outside does not."""
    lo, hi = entry.descriptor_range
    inside = [lo if math.isfinite(lo) else -1e300]
    if math.isfinite(hi):
        inside.append(hi)
    elif entry.allow_inf:
        inside.append(math.inf)
    else:
        inside.append(1e5 if entry.below_nyquist else 1e300)   # Nyquist: 3.1e5
    for value in inside:
        if entry.field == 'rate':
            _config(rate=value, observer_bandwidth=1e-3, control_bandwidth=1e-3,
                    feedforward_cutoff=1e-3, q_filter_cutoff=1e-3).validate()
        else:
            _config(**{entry.field: value}).validate()
        entry.check(value)
    outside = [math.nextafter(lo, -math.inf) if lo != POSITIVE_MINIMUM else 0.0, math.nan]
    if math.isfinite(hi):
        outside.append(math.nextafter(hi, math.inf))
    if not entry.allow_inf and not math.isfinite(hi):
        outside.append(math.inf)
    for value in outside:
        with pytest.raises(DesignError, match=entry.field):
            _config(**{entry.field: value}).validate()
        with pytest.raises(SettingError, match=entry.name):
            entry.check(value)


def test_bandwidths_must_also_be_below_nyquist_where_used():
    nyquist = math.pi * 100.0
    for name in ('observer_bandwidth', 'control_bandwidth', 'feedforward_cutoff'):
        with pytest.raises(DesignError, match=f'{name} .* Nyquist'):
            ControllerConfig.default('force', rate=100.0, **{name: nyquist}).validate()
    # the Q-filter matters for the DOB only, P_F for force mode only
    ControllerConfig.default('force', rate=100.0, q_filter_cutoff=nyquist).validate()
    with pytest.raises(DesignError, match='q_filter_cutoff'):
        ControllerConfig.default('force', variant='dob', rate=100.0,
                                 feedforward_cutoff=40.0, q_filter_cutoff=nyquist).validate()
    ControllerConfig.default('position', rate=100.0, feedforward_cutoff=1e9).validate()


def test_model_ranges_agree_with_the_sea_parameters():
    for s in MODEL:
        name = s.field[len(MODEL_PREFIX):]
        lo, _ = s.descriptor_range
        SeaParameters().replace(**{name: lo})
        s.check(lo)
        bad = 0.0 if lo > 0 else -1e-12
        with pytest.raises(ValueError, match=name):
            SeaParameters().replace(**{name: bad})
        with pytest.raises(SettingError, match=s.name):
            s.check(bad)


def test_choices_and_types_are_checked_with_the_setting_named():
    with pytest.raises(SettingError, match='controller must be one of'):
        setting('controller').check('gpio', 'force')
    setting('controller').check('gpio', 'position')
    with pytest.raises(SettingError, match='publish_estimates must be true or false'):
        setting('publish_estimates').check(1)
    with pytest.raises(SettingError, match='observer_bandwidth must be a number'):
        setting('observer_bandwidth').check(True)
    with pytest.raises(KeyError, match='no setting'):
        setting('bandwidth')
    assert setting('variant') is setting('controller')


@pytest.mark.parametrize('doc,tables', [
    ('ros.md', ('controller', 'node', 'plant', 'setpoint')),
    ('recording.md', ('recorder', 'replay'))])
def test_the_docs_tables_are_generated_from_the_table(doc, tables):
    text = (ROOT / 'docs' / doc).read_text()
    for name in tables:
        assert f'<!-- settings: {name} -->' in text
    assert render_docs(text) == text, f'stale: run python -m sea_adrc_ros.core.settings docs/{doc}'
    settings = {'controller': CONTROLLER_SETTINGS, 'node': NODE_SETTINGS,
                'recorder': RECORDER_SETTINGS, 'replay': REPLAY_SETTINGS,
                'plant': PLANT_SETTINGS, 'setpoint': SETPOINT_SETTINGS}
    for name in tables:
        for s in settings[name]:
            assert f'| `{s.name}` |' in text


def test_reeval_flags_are_generated_from_the_table(capsys):
    from sea_adrc_ros.tools.reeval import main
    with pytest.raises(SystemExit):
        main(['--help'])
    help_text = capsys.readouterr().out
    for s in DESIGN:
        if s.field not in ('mode', 'variant', 'rate'):
            assert '--' + s.name.replace('_', '-') in help_text
