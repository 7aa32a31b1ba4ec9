"""
Integration: a lockstep run recorded through the bringup, then used three ways.

The report, open-loop re-evaluation, and replay over DDS into a fresh controller node.
"""
import json
import math

from conftest import next_domain_id
from node_helpers import make_executor, Probe, spin_until
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import scenario_from_dict
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.replay_node import make_replay
from sea_adrc_ros.ros.qos import COMMAND_QOS
from sea_adrc_ros.tools.analysis import reevaluate
from sea_adrc_ros.tools.bag_records import load_recorded_run
from sea_adrc_ros.tools.bringup import controller_parameters, run_ros_scenario
from sea_adrc_ros.tools.report import make_report
from sensor_msgs.msg import JointState

SCENARIO = {
    'name': 'force_short', 'mode': 'force', 'duration': 0.6, 'rate': 1000.0,
    'controller': {'observer_bandwidth': 40.0, 'control_bandwidth': 10.0,
                   'feedforward_cutoff': 200.0},
    'setpoint': {'type': 'step', 'time': 0.2, 'initial': 0.0, 'final': 1.0},
    'load_torque': [{'type': 'sine', 'amplitude': 4.0, 'frequency': 3.0}],
    'controllers': ['model_eso', 'ladrc'],
}
STEP_TOPICS = ('/motor/joint_state', '/load/joint_state', '/motor/torque_command',
               '/controller/estimates', '/plant/true_state', '/clock')


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """Both controllers of a 0.6 s force scenario run through ROS and recorded."""
    scenario = scenario_from_dict(SCENARIO)
    folder = tmp_path_factory.mktemp('bags') / scenario.name
    bags, ros = {}, {}
    for variant in scenario.controllers:
        bags[variant] = folder / f'{variant}.mcap'
        ros[variant] = run_ros_scenario(scenario, variant, record=str(bags[variant]),
                                        domain_id=next_domain_id())
    return scenario, bags, ros


def test_a_lockstep_bag_has_one_message_per_step_per_topic(recorded):
    scenario, bags, ros = recorded
    reader = BagReader(bags['model_eso'])
    assert reader.complete
    steps = ros['model_eso'].steps
    assert steps == scenario.steps
    for topic in STEP_TOPICS:
        assert reader.topics[topic].count == steps, topic
    stamps = [m.log_time for m in reader.messages(topics=['/clock'])]
    np.testing.assert_array_equal(np.diff(stamps), 1_000_000)   # sim-time log times, 1 ms
    run = load_recorded_run(bags['model_eso'])
    assert run.steps == steps and not np.isnan(run.columns['tau_m']).any()


def test_report_from_the_bags_matches_the_offline_runner(recorded, tmp_path):
    scenario, bags, _ = recorded
    results = make_report(list(bags.values()), tmp_path, progress=None)
    assert (tmp_path / 'figures' / 'force_short.png').stat().st_size > 20000
    written = json.loads((tmp_path / 'metrics.json').read_text())
    assert written == json.loads(json.dumps(results))
    report = (tmp_path / 'report.md').read_text()
    assert '## force_short' in report and '| model_eso |' in report and '| ladrc |' in report
    for variant in scenario.controllers:
        offline = run_scenario(scenario, variant).metrics
        got = results['force_short'][variant]
        for key in ('rms_error', 'peak_error', 'effort_rms', 'torque_noise_rms'):
            assert got[key] == pytest.approx(offline[key], rel=1e-9), (variant, key)


def test_reevaluating_the_recorded_controller_reproduces_its_commands(recorded):
    scenario, bags, _ = recorded
    run = load_recorded_run(bags['model_eso'])
    assert run.mode == 'force' and run.controller == 'model_eso'
    same = reevaluate(run, scenario.controller_config('model_eso'))
    np.testing.assert_allclose(same['tau_new'], run.columns['tau_m'], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(same['estimates'][:, same['estimate_names'].index('f2')],
                               run.estimate('f2'), rtol=1e-9, atol=1e-9)
    other = reevaluate(run, scenario.controller_config('split_eso'))
    f2 = other['estimates'][:, other['estimate_names'].index('f2')]
    assert np.all(np.isfinite(other['tau_new']))
    late = run.columns['t'] > 0.3
    assert np.max(np.abs(f2[late] - run.estimate('f2')[late])) < 0.05 * np.max(
        np.abs(run.columns['f2_true']))


def test_replaying_the_bag_into_a_fresh_controller_reproduces_the_recorded_commands(recorded):
    """
    Every recorded sample, replayed over DDS, is answered with the recorded command.

    The sensor topics are best effort (as recorded), so the replay runs in lockstep with the
    controller: a motor sample goes out only once every earlier one was answered. No keep-last
    queue can then overflow, whatever the machine's load; the test needs no luck.
    """
    scenario, bags, _ = recorded
    recorded_run = load_recorded_run(bags['model_eso'])
    expected = dict(zip(np.round(recorded_run.columns['t'] * 1e9).astype(np.int64),
                        recorded_run.columns['tau_m']))
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    executor = make_executor(context, 'events')
    nodes = []
    try:
        params = list(controller_parameters(scenario, 'model_eso', sim_time=False))
        controller = ControllerNode(context=context, parameter_overrides=params)
        nodes.append(controller)
        probe = Probe(context)
        nodes.append(probe)
        answers = {}

        def on_command(msg: JointState):
            answers[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = \
                msg.effort[0]

        probe.listen('motor/torque_command', JointState, COMMAND_QOS, on_command)
        replay = make_replay(context, str(bags['model_eso']), rate=0.5,
                             topics=['/motor/joint_state', '/load/joint_state', '/setpoint'],
                             wait_for_subscribers=2.0)
        nodes.append(replay)
        for node in (controller, probe, replay):
            executor.add_node(node)
        sent = []   # motor samples published so far
        stalls = []

        def lockstep(topic, log_ns):
            if topic == '/motor/joint_state':
                if not spin_until(executor, lambda: len(answers) >= len(sent), 10.0):
                    stalls.append(len(sent))
                sent.append(log_ns)

        stats = replay.play(executor, before_publish=lockstep)
        spin_until(executor, lambda: len(answers) >= len(expected), 10.0)
        assert stats['topics']['/motor/joint_state'] == len(expected) == len(sent)
        missing = sorted(set(expected) - set(answers))
        assert not missing and not stalls, \
            f'{len(missing)} unanswered samples, first ones {missing[:10]}; stalls {stalls[:10]}'
        stamps = sorted(expected)
        got = np.array([answers[s] for s in stamps])
        want = np.array([expected[s] for s in stamps])
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        assert math.isclose(controller.controller.last_torque, want[-1], rel_tol=1e-9)
    finally:
        executor.shutdown()
        for node in nodes:      # its participant would keep the domain busy for the session
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _run_cli(args, env):
    import subprocess
    import sys
    from pathlib import Path
    exe = Path(sys.executable).with_name(args[0])
    return subprocess.run([str(exe)] + args[1:], capture_output=True, text=True, timeout=300,
                          env=env)


def test_report_and_reeval_command_lines(recorded, tmp_path, ros_env):
    _, bags, _ = recorded
    done = _run_cli(['sea_report', *map(str, bags.values()), '--out', str(tmp_path / 'r')],
                    ros_env)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().endswith('report.md')
    assert (tmp_path / 'r' / 'figures' / 'force_short.png').exists()
    done = _run_cli(['sea_reeval', str(bags['model_eso']), '--controller', 'split_eso',
                     '--observer-bandwidth', '60', '--csv', str(tmp_path / 'e.csv'),
                     '--plot', str(tmp_path / 'e.png')], ros_env)
    assert done.returncode == 0, done.stderr
    assert 'command_rms_difference' in done.stdout
    header = (tmp_path / 'e.csv').read_text().splitlines()[0]
    assert header.startswith('t,tau_recorded,tau_new,theta_m_new')
    assert (tmp_path / 'e.png').stat().st_size > 10000
    bad = _run_cli(['sea_reeval', str(bags['model_eso']), '--controller', 'gpio'], ros_env)
    assert bad.returncode == 1 and 'not a force controller' in bad.stderr


def test_demo_runs_scenarios_through_ros_and_prints_the_report_path(tmp_path, ros_env):
    import subprocess
    import sys
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.demo', '--out', str(tmp_path),
                           '--scenario', 'position_noise', '--duration', '0.3'],
                          capture_output=True, text=True, timeout=300, env=ros_env)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert any(line.startswith('[1/1] position_noise (position): eladrc rms') for line in lines)
    assert lines[-1].endswith(str(tmp_path / 'report' / 'report.md'))
    assert (tmp_path / 'bags' / 'position_noise' / 'model_eso.mcap').exists()
    assert (tmp_path / 'report' / 'figures' / 'position_noise.png').exists()
