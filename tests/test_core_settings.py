"""
Core (no ROS): the one parameter table, its ranges against validation, the docs tables.

Then the table's checks, messages, range texts and generated docs with by-hand values.
"""
from dataclasses import fields
import math
from pathlib import Path

import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import POSITIVE_FIELDS, SEA_FIELDS, SEA_UNITS, SeaParameters
from sea_adrc_ros.core.settings import (check_values, CONTROLLER_SETTINGS, main, markdown_table,
                                        MODEL_PREFIX, NODE_SETTINGS, PLANT_SETTINGS,
                                        POSITIVE_MINIMUM, RECORDER_SETTINGS, render_docs,
                                        REPLAY_SETTINGS, SETPOINT_SETTINGS, Setting, setting,
                                        SettingError, VARIANTS)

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


# -- the table's checks, texts and generated docs, by hand values ------------------------------
# Each expectation is the documented contract (the messages name the setting and its range,
# docs/ros.md's table format), written out by hand, not recomputed with the code under test.

TABLE_1 = {'I_M': 5.25e-6, 'I_L': 0.0225, 'C_M': 4.5356e-6, 'C_L': 0.4697, 'K_L': 0.16,
           'k': 0.48, 'N': 20.0}
"""Table 1 of the paper, by hand (the model settings' defaults)."""

HEADER = ('| parameter | default | unit | range | read-only | description |\n'
          '|---|---|---|---|---|---|')


def _recorder(name):
    return next(s for s in RECORDER_SETTINGS if s.name == name)


def _raises(entry, value, message, mode='force'):
    """Check that ``entry.check(value)`` raises exactly ``message``."""
    with pytest.raises(SettingError) as error:
        entry.check(value, mode)
    assert str(error.value) == message


def test_where_each_setting_applies():
    everywhere = setting('observer_bandwidth')
    force_mode, dob, tdc = (setting('feedforward_cutoff'), setting('q_filter_cutoff'),
                            setting('tdc_inertia'))
    cases = [('force', 'ladrc'), ('force', 'dob'), ('force', 'tdc'), ('position', 'gpio'),
             ('position', 'model_eso')]
    assert [everywhere.applies(*c) for c in cases] == [True] * 5
    assert [force_mode.applies(*c) for c in cases] == [True, True, True, False, False]
    assert [dob.applies(*c) for c in cases] == [False, True, False, False, False]
    assert [tdc.applies(*c) for c in cases] == [False, False, True, False, False]


def test_defaults_and_choices_per_mode():
    controller = setting('controller')
    assert controller.default_for() == 'ladrc'                 # force is the default mode
    assert controller.default_for('position') == 'eladrc'
    assert setting('control_bandwidth').default_for('position') == 20.0
    assert setting('rate').default_for('position') == 1000.0  # not mode-dependent
    assert controller.choices_for() == ('ladrc', 'model_eso', 'split_eso', 'dob', 'tdc')
    assert controller.choices_for('position') == \
        ('eladrc', 'gpio', 'gpio_steady', 'model_eso')
    assert setting('eso_form').choices_for('position') == ('current', 'predictor')
    assert setting('rate').choices_for() is None


def test_descriptor_ranges_by_hand():
    assert setting('rate').descriptor_range == (1.0, 100000.0)
    # '> 0' is the smallest positive double in a descriptor (inclusive bounds only)
    assert setting('observer_bandwidth').descriptor_range == (POSITIVE_MINIMUM, math.inf)
    assert POSITIVE_MINIMUM == 2.2250738585072014e-308
    assert setting('torque_limit').descriptor_range == (POSITIVE_MINIMUM, math.inf)
    assert setting('stamp_tolerance').descriptor_range == (0.0, 1.0)
    assert Setting('x', 'float', 0.0).descriptor_range == (-math.inf, math.inf)
    # an exclusive bound other than 0 stays as it is
    assert Setting('x', 'float', 2.0, minimum=1.0, exclusive=True).descriptor_range == \
        (1.0, math.inf)
    assert Setting('x', 'float', 0.0, maximum=3.0).descriptor_range == (-math.inf, 3.0)


def test_number_checks_name_the_setting_and_its_range():
    rate = setting('rate')
    rate.check(1.0)
    rate.check(100000.0)
    rate.check(5)                                             # an int is a number
    _raises(rate, 0.5, 'rate must be a number in [1, 100000], got 0.5')
    _raises(rate, 100000.5, 'rate must be a number in [1, 100000], got 100000.5')
    _raises(rate, math.nan, 'rate must be a number in [1, 100000], got nan')
    _raises(rate, True, 'rate must be a number in [1, 100000], got True')
    _raises(rate, '1000', "rate must be a number in [1, 100000], got '1000'")
    _raises(rate, math.inf, 'rate must be finite')
    bandwidth = setting('observer_bandwidth')
    bandwidth.check(POSITIVE_MINIMUM)
    _raises(bandwidth, 0.0, 'observer_bandwidth must be a number > 0, got 0.0')
    _raises(bandwidth, -1.0, 'observer_bandwidth must be a number > 0, got -1.0')
    _raises(bandwidth, math.inf, 'observer_bandwidth must be finite')
    setting('torque_limit').check(math.inf)                   # inf: no limit
    _raises(setting('torque_limit'), -math.inf, 'torque_limit must be a number > 0, got -inf')
    _raises(setting('torque_limit'), 0.0, 'torque_limit must be a number > 0, got 0.0')
    inclusive = Setting('offset', 'float', 0.0, minimum=0.0)
    inclusive.check(0.0)
    _raises(inclusive, -0.5, 'offset must be a number >= 0, got -0.5')
    at_most = Setting('gain', 'float', 0.0, maximum=2.5)
    at_most.check(-1e300)
    at_most.check(2.5)
    _raises(at_most, 3.0, 'gain must be a number <= 2.5, got 3.0')
    Setting('free', 'float', 0.0).check(-1e300)
    _raises(Setting('free', 'float', 0.0), math.nan, 'free must be a number, got nan')


def test_whole_numbers_are_checked_as_whole_numbers():
    chunk = _recorder('chunk_size')
    chunk.check(1024)
    chunk.check(1 << 30)
    _raises(chunk, 2048.0, 'chunk_size must be a whole number in [1024, 1.07374e+09], got 2048.0')
    _raises(chunk, True, 'chunk_size must be a whole number in [1024, 1.07374e+09], got True')
    _raises(chunk, 1023, 'chunk_size must be a number in [1024, 1.07374e+09], got 1023')
    _raises(chunk, (1 << 30) + 1,
            'chunk_size must be a number in [1024, 1.07374e+09], got 1073741825')
    _raises(Setting('n', 'int', 0), 0.5, 'n must be a whole number, got 0.5')


def test_lists_bools_and_strings():
    topics = _recorder('topics')
    topics.check([])
    topics.check(['a', 'b'])
    topics.check(('a',))
    _raises(topics, 'a', "topics must be a list of strings, got 'a'")
    _raises(topics, ['a', 1], "topics must be a list of strings, got ['a', 1]")
    numbers = Setting('noise', 'floats', [0.0])
    numbers.check([0, 1.5])
    _raises(numbers, [True], 'noise must be a list of numbers, got [True]')
    _raises(numbers, ['1'], "noise must be a list of numbers, got ['1']")
    _raises(numbers, 1.0, 'noise must be a list of numbers, got 1.0')
    Setting('profile', 'spec', '').check({'type': 'step'})   # parsed by core.profiles
    Setting('profile', 'spec', '').check(None)
    flag = setting('publish_estimates')
    flag.check(False)
    _raises(flag, 1, 'publish_estimates must be true or false, got 1')
    _raises(flag, 'true', "publish_estimates must be true or false, got 'true'")
    joint = setting('motor_joint')
    joint.check('any name')
    _raises(joint, 3, 'motor_joint must be a string, got 3')
    _raises(setting('eso_form'), 'fused',
            "eso_form must be one of ['current', 'predictor'], got 'fused'")
    _raises(setting('controller'), 'ladrc',
            "controller must be one of ['eladrc', 'gpio', 'gpio_steady', 'model_eso'], "
            "got 'ladrc'", mode='position')
    setting('controller').check('tdc', 'force')


def test_check_values_checks_only_the_given_names_in_the_given_mode():
    check_values(CONTROLLER_SETTINGS, {'controller': 'gpio', 'rate': 500.0}, 'position')
    check_values(CONTROLLER_SETTINGS, {})
    with pytest.raises(SettingError, match='^controller must be one of'):
        check_values(CONTROLLER_SETTINGS, {'controller': 'gpio'})
    # the first bad one in table order raises
    with pytest.raises(SettingError, match='^rate '):
        check_values(CONTROLLER_SETTINGS, {'torque_limit': -1.0, 'rate': 0.0})


def test_lookup_by_parameter_name_or_field():
    assert setting('controller').field == 'variant'
    assert setting('variant').name == 'controller'
    assert setting('model.k').field == 'model.k'
    assert setting('measurement_timeout').field is None      # a node setting
    with pytest.raises(KeyError) as error:
        setting('bandwidth')
    assert "no setting 'bandwidth'; known: [" in str(error.value)
    assert "'control_bandwidth'" in str(error.value)


def test_the_model_settings_are_table_1_with_their_units_and_ranges():
    model = [s for s in CONTROLLER_SETTINGS if s.name.startswith(MODEL_PREFIX)]
    assert [s.name for s in model] == ['model.' + f for f in TABLE_1]
    for s in model:
        name = s.name[len('model.'):]
        assert (s.kind, s.field, s.default, s.unit) == \
            ('float', 'model.' + name, TABLE_1[name], SEA_UNITS[name])
        assert getattr(SeaParameters(), name) == TABLE_1[name]
        assert s.description == \
            f"Controller's model: {name} (default Table 1; independent of the plant's)"
        assert (s.minimum, s.maximum, s.exclusive, s.allow_inf, s.read_only) == \
            (0.0, None, name in ('I_M', 'I_L', 'k', 'N'), False, False)
    assert set(POSITIVE_FIELDS) < set(SEA_FIELDS)


def test_range_texts_as_the_docs_print_them():
    assert setting('mode').range_text() == 'force \\| position'
    assert setting('rate').range_text() == 'in [1, 100000]'
    assert setting('observer_bandwidth').range_text() == '> 0, < π·rate'
    assert setting('torque_limit').range_text() == '> 0, .inf: none'
    assert setting('motor_joint').range_text() == ''
    assert setting('publish_estimates').range_text() == ''
    assert _recorder('topics').range_text() == ''
    assert Setting('free', 'float', 0.0).range_text() == 'any'
    assert Setting('n', 'int', 0, minimum=-1).range_text() == '>= -1'
    assert Setting('x', 'float', 0.0, maximum=2.5).range_text() == '<= 2.5'
    assert setting('controller').range_text() == \
        'ladrc \\| model_eso \\| split_eso \\| dob \\| tdc'      # force by default
    assert setting('controller').range_text('position') == \
        'eladrc \\| gpio \\| gpio_steady \\| model_eso'


def test_markdown_table_rows_by_hand():
    rows = [
        Setting('gain', 'float', 1.5, 'N m', 'A gain | with a bar', minimum=0.0,
                maximum=2.0, read_only=True),
        Setting('limit', 'float', math.inf, '', 'No limit by default', minimum=0.0,
                exclusive=True, allow_inf=True, used_by='force mode'),
        Setting('enabled', 'bool', False, '', 'A flag'),
        Setting('name', 'str', lambda mode: mode[0], '', 'Per mode',
                choices=lambda mode: (mode, 'other')),
        Setting('count', 'int', 3, 'messages', 'Free'),
    ]
    assert markdown_table(rows) == HEADER + '\n' + '\n'.join([
        '| `gain` | 1.5 | N m | in [0, 2] | yes | A gain \\| with a bar |',
        '| `limit` | .inf | – | > 0, .inf: none | no | No limit by default (force mode) |',
        '| `enabled` | false | – | – | no | A flag |',
        '| `name` | f (force) / p (position) | – | force: force \\| other; position: '
        'position \\| other | no | Per mode |',
        '| `count` | 3 | messages | any | no | Free |'])
    assert markdown_table(()) == HEADER
    assert markdown_table([Setting('on', 'bool', True, '', 'B')]).endswith(
        '| `on` | true | – | – | no | B |')


BLOCK = '<!-- settings: {} -->\nstale rows\n<!-- /settings -->'


def test_render_docs_rewrites_each_block_and_keeps_the_text_around():
    text = 'intro\n' + BLOCK.format('node') + '\nbetween\n' + BLOCK.format('recorder') + '\nend'
    out = render_docs(text)
    assert out.startswith('intro\n<!-- settings: node -->\n' + HEADER + '\n| `motor_joint` |')
    assert 'stale rows' not in out
    assert out.count('<!-- /settings -->') == 2
    middle = out.split('<!-- /settings -->')
    assert middle[1].startswith('\nbetween\n<!-- settings: recorder -->\n' + HEADER)
    assert middle[2] == '\nend'
    assert render_docs(out) == out                            # idempotent
    assert render_docs('no tables here') == 'no tables here'
    assert render_docs('') == ''
    with pytest.raises(ValueError, match="^bad generated-table block 'nodes'$"):
        render_docs(BLOCK.format('nodes'))
    with pytest.raises(ValueError, match="^bad generated-table block 'node'$"):
        render_docs('<!-- settings: node -->\nnever closed')


def test_main_rewrites_the_given_files_and_defaults_to_docs_ros_md(tmp_path, monkeypatch,
                                                                   capsys):
    first, second = tmp_path / 'a.md', tmp_path / 'b.md'
    first.write_text('# A\n' + BLOCK.format('replay') + '\n')
    second.write_text('plain\n')
    assert main([str(first), str(second)]) == 0
    assert capsys.readouterr().out == f'updated {first}\nupdated {second}\n'
    assert first.read_text().startswith(
        '# A\n<!-- settings: replay -->\n' + HEADER + '\n| `bag` |')
    assert second.read_text() == 'plain\n'
    # no paths: docs/ros.md of the working directory; argv None: the command line
    (tmp_path / 'docs').mkdir()
    ros_md = tmp_path / 'docs' / 'ros.md'
    ros_md.write_text(BLOCK.format('setpoint'))
    monkeypatch.chdir(tmp_path)
    assert main([]) == 0
    assert capsys.readouterr().out == 'updated docs/ros.md\n'
    assert '| `profile` |' in ros_md.read_text()
    monkeypatch.setattr('sys.argv', ['settings', str(second)])
    assert main() == 0
    assert capsys.readouterr().out == f'updated {second}\n'


def test_a_node_default_differs_from_the_design_default_only_where_set():
    limit = setting('torque_limit')
    assert (limit.default_for(), limit.node_default_for()) == (math.inf, 1.0)
    assert setting('torque_rate_limit').node_default_for('position') == 100.0
    # without a node default a node declares the design default of its mode
    assert setting('controller').node_default_for() == 'ladrc'
    assert setting('controller').node_default_for('position') == 'eladrc'
    assert setting('rate').node_default_for() == 1000.0
    row = markdown_table([Setting('cap', 'float', math.inf, 'N m', 'Cap', node_default=2.0)])
    assert row.endswith('| `cap` | 2.0 (node); .inf (core, scenarios) | N m | any | no | Cap |')
