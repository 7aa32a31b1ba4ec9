"""
Bags of the K-form nodes read back (issue 12 item 5): ``tools/analysis.py: load_multi_bag``.

The bag is recorded by ``sea_bringup LEG --duration 1.6 --record B`` (once per module; 1.6 s
holds the hip's, knee's and ankle's setpoint steps at 0.5, 1.0 and 1.5 s, so no actuator
agrees by sitting still) and compared with the offline runner
(``core/runner.py: run_multi_scenario``) per actuator.
"""
import math
import subprocess
import sys

from _report_bags import FLOAT64, NOT_CDR, raw_bag
import numpy as np
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.runner import run_multi_scenario
from sea_adrc_ros.core.scenario import load_multi_scenario
from sea_adrc_ros.tools.analysis import run_metrics
from sea_adrc_ros.tools.bag_records import (ACTUATOR, is_multi_actuator_bag, load_multi_bag,
                                            PUBLISHED_EXTRAS, variant_from_topics)
from sea_adrc_ros.tools.report import multi_bag_folder

LEG = 'config/scenarios/leg_three_actuators.yaml'
DURATION = 1.6
_BAGS = {}


@pytest.fixture
def leg_bag(tmp_path_factory, ros_env):
    """Return the path of the leg's bag, recorded by ``sea_bringup`` on the first use."""
    if 'leg' not in _BAGS:
        path = tmp_path_factory.mktemp('k_bag') / 'leg.mcap'
        done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.bringup', LEG,
                               '--duration', str(DURATION), '--record', str(path)],
                              env=ros_env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, done.stderr[-2000:]
        _BAGS['leg'] = path
    return _BAGS['leg']


@pytest.fixture(scope='module')
def offline():
    return run_multi_scenario(load_multi_scenario(LEG).with_duration(DURATION))


def _same(a, b):
    return a == b or (isinstance(a, float) and isinstance(b, float)
                      and math.isnan(a) and math.isnan(b))


def test_a_k_bag_loads_into_one_record_per_actuator_equal_to_the_offline_runner(
        leg_bag, offline):
    assert is_multi_actuator_bag(leg_bag)
    loaded = load_multi_bag(leg_bag)
    assert list(loaded) == ['hip', 'knee', 'ankle']
    for name, run in loaded.items():
        expected = offline[name]
        assert run.label == expected.label and run.configuration[ACTUATOR] == name
        described = (run.mode, run.variant, run.rate)
        assert described == (expected.mode, expected.variant, expected.rate)
        assert run.model == expected.model and run.events == expected.events
        assert run.steps == expected.steps and run.has_truth
        for column, values in expected.columns.items():
            np.testing.assert_allclose(run.columns[column], values, rtol=0, atol=1e-9,
                                       err_msg=f'{name} {column}')
        width = len(expected.estimate_names)      # the node appends its extra values
        assert run.estimate_names[:width] == expected.estimate_names
        np.testing.assert_allclose(run.estimates[:, :width], expected.estimates, rtol=0,
                                   atol=1e-9, err_msg=name)
        assert np.max(np.abs(run.columns['tau_m'])) > 0.01, name   # not a run of zeros
        metrics = run_metrics(run)
        for key, value in expected.metrics.items():
            if key in metrics:
                assert _same(metrics[key], value) or metrics[key] == pytest.approx(
                    value, abs=1e-9), f'{name} {key}'


def test_the_single_loader_keeps_reading_single_bags_only(leg_bag, tmp_path):
    from rclpy.serialization import serialize_message
    from sea_adrc_ros.bag.writer import BagWriter
    from sensor_msgs.msg import JointState
    single = tmp_path / 'single.mcap'
    with BagWriter(str(single)) as bag:
        for topic in ('/motor/joint_state', '/load/joint_state', '/joint_states'):
            channel = bag.add_topic(topic, 'sensor_msgs/msg/JointState')
            bag.write(channel, serialize_message(JointState(name=['j'], position=[0.0])),
                      log_time=0)
    assert not is_multi_actuator_bag(single)    # both forms: read as a single bag


def test_a_foreign_joint_states_topic_is_one_input_error(tmp_path):
    path = raw_bag(tmp_path / 'float.mcap', [('/joint_states', 'std_msgs/msg/Float64', FLOAT64)])
    with pytest.raises(InputError, match='/joint_states holds std_msgs/msg/Float64, not '
                                         'sensor_msgs/msg/JointState'):
        load_multi_bag(path)


def test_a_damaged_k_message_is_one_input_error_naming_the_topic(tmp_path):
    path = raw_bag(tmp_path / 'damaged.mcap',
                   [('/torque_commands', 'sensor_msgs/msg/JointState', NOT_CDR)])
    assert is_multi_actuator_bag(path)
    with pytest.raises(InputError, match=r'damaged.mcap: /torque_commands: a message is not '
                                         r'a valid sensor_msgs/msg/JointState'):
        load_multi_bag(path)


def test_a_k_bag_without_configurations_or_estimates_names_no_actuators(leg_bag, tmp_path):
    from sea_adrc_ros.bag.reader import BagReader
    from sea_adrc_ros.bag.writer import BagWriter
    path = tmp_path / 'joints_only.mcap'
    reader = BagReader(leg_bag)
    with BagWriter(str(path)) as bag:
        channel = bag.add_topic('/joint_states', 'sensor_msgs/msg/JointState')
        for m in reader.messages(topics={'/joint_states'}):
            bag.write(channel, m.data, log_time=m.log_time)
    with pytest.raises(InputError, match='joints_only.mcap: no actuators'):
        load_multi_bag(path)


def test_a_file_that_is_no_bag_is_one_input_error(tmp_path):
    path = tmp_path / 'notes.mcap'
    path.write_text('not a bag\n')
    with pytest.raises(InputError) as caught:
        load_multi_bag(path)
    assert 'notes.mcap' in str(caught.value) and '\n' not in str(caught.value)


def test_the_open_loop_variant_is_inferred_from_its_estimates():
    """``open_loop`` has no observer: extras only, its law the setpoint (fails on old code)."""
    names = PUBLISHED_EXTRAS                    # setpoint, tau_m, tau_unsaturated, tau_load_hat
    ramp = np.linspace(0.0, 1.0, 10)
    setpoint = np.full(30, 0.4)
    unsaturated = np.concatenate([0.4 * ramp, setpoint[10:]])    # an engage ramp, then u = r
    sends = np.column_stack([setpoint, np.minimum(unsaturated, 0.3), unsaturated,
                             np.full(30, np.nan)])
    assert variant_from_topics('force', names, estimates=sends) == 'open_loop'
    assert variant_from_topics('position', names, estimates=sends) == 'open_loop'
    # extras only, but the command is no setpoint: a bag that names nothing
    other = sends.copy()
    other[:, 2] = np.sin(np.arange(30))
    assert variant_from_topics('force', names, estimates=other) == ''
    assert variant_from_topics('force', names) == ''          # no values to judge
    assert variant_from_topics('force', ()) == ''


def test_an_open_loop_single_bag_without_configuration_is_labelled_open_loop(tmp_path):
    from _report_bags import FORCE, offline_run, write_user_bag
    from sea_adrc_ros.tools.bag_records import load_recorded_run
    scenario, record = offline_run(dict(FORCE, controllers=['open_loop']))
    path = write_user_bag(tmp_path / 'ladrc.mcap', scenario, record, configuration=False,
                          diagnostics=False)
    run = load_recorded_run(path)
    assert run.label == 'open_loop' and run.configuration['described_by'] == 'fallback'


def _tool(module, *args, env=None):
    return subprocess.run([sys.executable, '-m', f'sea_adrc_ros.tools.{module}', *map(str, args)],
                          env=env, capture_output=True, text=True, timeout=120)


def test_sea_report_gives_a_k_bag_one_panel_group_per_actuator_next_to_a_single_bag(
        leg_bag, tmp_path):
    import json

    from _report_bags import offline_run, write_user_bag
    scenario, record = offline_run()
    single = write_user_bag(tmp_path / 'user_force' / 'split_eso.mcap', scenario, record)
    out = tmp_path / 'report'
    done = _tool('report', leg_bag, single, '--out', out)
    assert done.returncode == 0, done.stderr
    name = multi_bag_folder(leg_bag)                          # <its folder>_leg
    assert name.endswith('_leg')
    folder = out / name
    report = (out / 'report.md').read_text()
    assert '## user_force' in report                          # the single bag, as today
    assert '## K-actuator bags' in report and f'({name}/report.md)' in report
    own = (folder / 'report.md').read_text()
    for actuator in ('hip', 'knee', 'ankle'):
        assert f'## {actuator}\n' in own
        assert (folder / 'figures' / f'{actuator}.png').stat().st_size > 0
    metrics = json.loads((out / 'metrics.json').read_text())
    assert set(metrics[name]) == {'hip/model_eso', 'knee/eladrc', 'ankle/split_eso'}
    assert set(metrics['user_force']) == {'split_eso'}
    assert metrics[name]['knee/eladrc']['steps'] == round(DURATION * 1000)


@pytest.mark.parametrize('actuator, variant', [('hip', 'model_eso'), ('knee', 'eladrc'),
                                               ('ankle', 'split_eso')])
def test_sea_reeval_of_an_actuators_own_controller_reproduces_its_recorded_commands(
        leg_bag, actuator, variant, capsys):
    """The actuator's record and recorded configuration (model, tuning) are its own."""
    from sea_adrc_ros.tools import reeval
    assert reeval.main([str(leg_bag), '--actuator', actuator, '--controller', variant]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f'{leg_bag} [{actuator}]: recorded {variant} ')
    values = {line.split(':')[0].strip(): float(line.split(':')[1].split()[0])
              for line in out.splitlines()[1:]}
    assert values['steps'] == round(DURATION * 1000)
    assert values['recorded_command_rms'] > 1e-3
    assert values['command_rms_difference'] < 1e-9


def test_sea_reeval_of_another_tuning_on_one_actuator_differs(leg_bag, tmp_path):
    csv_path = tmp_path / 'knee.csv'
    done = _tool('reeval', leg_bag, '--actuator', 'knee', '--controller', 'eladrc',
                 '--observer-bandwidth', '80', '--csv', csv_path)
    assert done.returncode == 0, done.stderr
    difference = [line for line in done.stdout.splitlines() if 'command_rms_difference' in line]
    assert float(difference[0].split(':')[1].split()[0]) > 1e-4
    assert len(csv_path.read_text().splitlines()) == round(DURATION * 1000) + 1


def test_sea_reeval_of_a_k_bag_without_actuator_is_one_line_listing_them(leg_bag):
    done = _tool('reeval', leg_bag, '--controller', 'eladrc')
    assert done.returncode == 1 and done.stdout == ''
    assert done.stderr.splitlines() == [
        f'sea_reeval: error: {leg_bag}: a K-actuator bag: choose one with --actuator NAME '
        '(actuators: hip, knee, ankle)']
    done = _tool('reeval', leg_bag, '--controller', 'eladrc', '--actuator', 'foot')
    assert done.returncode == 1
    assert done.stderr.strip().endswith('--actuator foot: no such actuator (actuators: hip, '
                                        'knee, ankle)')


def test_sea_reeval_refuses_actuator_on_a_single_bag(tmp_path):
    from _report_bags import offline_run, write_user_bag
    scenario, record = offline_run()
    single = write_user_bag(tmp_path / 'user_force' / 'split_eso.mcap', scenario, record)
    done = _tool('reeval', single, '--controller', 'ladrc', '--actuator', 'hip')
    assert done.returncode == 1 and 'not a K-actuator bag' in done.stderr
    assert len(done.stderr.splitlines()) == 1


def _copy_without(source, path, dropped):
    """Copy the bag ``source`` to ``path`` without the topics ``dropped``."""
    from sea_adrc_ros.bag.reader import BagReader
    from sea_adrc_ros.bag.writer import BagWriter
    reader = BagReader(source)
    with BagWriter(str(path)) as bag:
        channels = {topic: bag.add_topic(topic, info.msg_type)
                    for topic, info in reader.topics.items() if topic not in dropped}
        for m in reader.messages(topics=set(channels)):
            bag.write(channels[m.topic], m.data, log_time=m.log_time)
    return path


def test_a_k_bag_without_its_controller_configuration_falls_back_per_actuator(
        leg_bag, offline, tmp_path):
    """Mode and variant from each actuator's diagnostics, events from the plant's part."""
    path = _copy_without(leg_bag, tmp_path / 'no_config.mcap', {'/controller/configuration'})
    loaded = load_multi_bag(path)
    assert list(loaded) == ['hip', 'knee', 'ankle']
    for name, run in loaded.items():
        expected = offline[name]
        assert run.configuration['described_by'] == 'fallback'
        assert (run.mode, run.variant, run.label) == (expected.mode, expected.variant,
                                                      expected.label)
        assert run.rate == pytest.approx(expected.rate) and run.events == expected.events
        np.testing.assert_allclose(run.columns['tau_m'], expected.columns['tau_m'], rtol=0,
                                   atol=1e-9)


def test_a_k_bag_with_neither_configuration_names_its_actuators_by_the_estimates(
        leg_bag, tmp_path):
    path = _copy_without(leg_bag, tmp_path / 'bare.mcap', {
        '/controller/configuration', '/plant/configuration', '/diagnostics'})
    loaded = load_multi_bag(path)
    assert list(loaded) == ['hip', 'knee', 'ankle']        # the estimates' order
    assert [run.variant for run in loaded.values()] == ['model_eso', 'eladrc', 'split_eso']
