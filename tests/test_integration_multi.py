"""
K actuators end to end (issue 12): the leg's three SEAs through the K-form nodes.

All nodes in one executor (``tools/bringup.py: run_ros_scenario``) and as separate
processes (the installed executables with params files), both against the offline runner
(``core/runner.py: run_multi_scenario``) per actuator to 1e-9; ``sea_bringup`` and
``make demo`` on the leg scenario, with the recording.
"""
from dataclasses import replace
import subprocess
import sys

from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import make_executor, Probe, spin_until
import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.core.runner import run_multi_scenario
from sea_adrc_ros.core.scenario import load_multi_scenario
from sea_adrc_ros.ros.msgs import stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, DIAGNOSTICS_QOS
from sea_adrc_ros.tools.bringup import (controller_parameters, plant_parameters, run_ros_scenario,
                                        setpoint_parameters)
from sensor_msgs.msg import JointState
import yaml

LEG = 'config/scenarios/leg_three_actuators.yaml'
COMPARED = ('tau_m', 'theta_m', 'theta_l', 'theta_m_meas', 'theta_l_meas', 'setpoint')


@pytest.fixture(scope='module')
def leg():
    # 1.6 s: the hip's and the knee's setpoint steps (0.5 s, 1.0 s) and the ankle's (1.5 s)
    return load_multi_scenario(LEG).with_duration(1.6)


@pytest.fixture(scope='module')
def offline(leg):
    return run_multi_scenario(leg)


def test_the_leg_through_the_k_nodes_equals_the_offline_runner_per_actuator(
        leg, offline, domain_id):
    ros = run_ros_scenario(leg, domain_id=domain_id, log_level='warn')
    assert list(ros) == ['hip', 'knee', 'ankle']
    for name, record in ros.items():
        assert record.steps == leg.steps and record.source == 'ros'
        assert record.label == offline[name].label
        for column in COMPARED:
            np.testing.assert_allclose(record.columns[column], offline[name].columns[column],
                                       rtol=0, atol=1e-9, err_msg=f'{name} {column}')
        width = len(offline[name].estimate_names)   # ROS appends the node's extra values
        assert record.estimate_names[:width] == offline[name].estimate_names
        np.testing.assert_allclose(record.estimates[:, :width], offline[name].estimates,
                                   rtol=0, atol=1e-9, err_msg=name)
        # each actuator really moved (a run of zeros would also agree)
        assert np.max(np.abs(record.columns['tau_m'])) > 0.01, name


def _params_file(path, node, params):
    values = {p.name: p.value for p in params}
    path.write_text(yaml.safe_dump({node: {'ros__parameters': values}}))
    return str(path)


def test_the_k_nodes_as_separate_processes_equal_the_offline_runner(
        leg, offline, tmp_path, ros_env, ros_context):
    """
    The installed plant, controller and setpoint processes, params files, lockstep.

    Constant setpoints: across processes a setpoint change reaches the controller through
    /clock and the setpoint node, two hops that race the plant's one (in one executor the
    order is fixed), so a step's sample is not exact there.
    """
    constants = {'hip': 0.3, 'knee': -0.4, 'ankle': 0.6}
    short = replace(leg.with_duration(0.6), actuators=tuple(
        replace(c, scenario=replace(c.scenario, setpoint=constants[c.name]))
        for c in leg.actuators))
    expected = run_multi_scenario(short)
    plant_params = [p for p in plant_parameters(short) if p.name != 'autostart']
    files = {
        'plant_node': _params_file(tmp_path / 'plant.yaml', 'plant_node', plant_params),
        'controller_node': _params_file(
            tmp_path / 'controller.yaml', 'controller_node',
            controller_parameters(short) + [Parameter('diagnostics_period', value=0.1)]),
        'setpoint_node': _params_file(tmp_path / 'setpoint.yaml', 'setpoint_node',
                                      setpoint_parameters(short)),
    }
    probe = Probe(ros_context)
    commands = []
    # reliable like COMMAND_QOS, but a history deep enough that a busy test process keeps all
    deep = QoSProfile(depth=5000, reliability=COMMAND_QOS.reliability,
                      durability=COMMAND_QOS.durability)
    listener = probe.listen('torque_commands', JointState, deep, commands.append)
    probe.listen('/diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
    ex = make_executor(ros_context)
    ex.add_node(probe)

    def start(node):
        return subprocess.Popen([sys.executable, '-m', f'sea_adrc_ros.nodes.{node}',
                                 '--ros-args', '--params-file', files[node], '--log-level',
                                 'warn'], env=ros_env, stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True)
    processes = [start('controller_node'), start('setpoint_node')]
    try:
        # the plant starts as soon as the controller listens: our probe must hear it first,
        # and the controller must hold every setpoint (its diagnostics say so)
        assert spin_until(ex, lambda: listener.get_publisher_count() > 0, timeout=60.0)

        def has_setpoints():
            if not probe.received['/diagnostics']:
                return False
            values = {s.name.split(': ')[-1].split()[0]: {kv.key: kv.value for kv in s.values}
                      for s in probe.received['/diagnostics'][-1].status}
            return all(float(values.get(n, {}).get('setpoint', 'nan')) == constants[n]
                       for n in constants)
        assert spin_until(ex, has_setpoints, timeout=60.0), 'setpoints never reached it'
        spin_until(ex, lambda: False, timeout=0.3)
        plant = start('plant_node')
        processes.append(plant)
        assert spin_until(ex, lambda: plant.poll() is not None, timeout=120.0)
        spin_until(ex, lambda: False, timeout=0.3)
        assert plant.returncode == 0, plant.stdout.read()
    finally:
        for process in processes:
            if process.poll() is None:
                process.send_signal(2)
        for process in processes:
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
        ex.shutdown()
        probe.destroy_node()
    by_stamp = {}
    for c in commands:   # the first answer of each stamp (a stop's zero reuses the last one)
        entry = by_stamp.setdefault(stamp_to_ns(c.header.stamp), {})
        for name, effort in zip(c.name, c.effort):
            entry.setdefault(name, effort)
    stamps = sorted(by_stamp)[:short.steps]
    assert len(stamps) == short.steps and stamps[0] == 0
    for name in short.names:
        torque = np.array([by_stamp[s][f'{name}_motor'] for s in stamps])
        np.testing.assert_allclose(torque, expected[name].columns['tau_m'], rtol=0, atol=1e-9,
                                   err_msg=name)


def test_sea_bringup_runs_the_leg_writes_the_csv_and_records_the_k_topics(tmp_path, ros_env):
    csv, bag = tmp_path / 'leg.csv', tmp_path / 'leg.mcap'
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.bringup', LEG,
                           '--duration', '0.3', '--csv', str(csv), '--record', str(bag)],
                          capture_output=True, text=True, timeout=300, env=ros_env)
    assert done.returncode == 0, done.stderr
    assert 'leg_three_actuators: 3 actuators, 300 steps' in done.stdout
    labels = [line.split(',', 1)[0] for line in csv.read_text().splitlines()[1:]]
    assert [labels.count(x) for x in ('hip/model_eso', 'knee/eladrc', 'ankle/split_eso')] \
        == [300, 300, 300]
    reader = BagReader(bag)
    assert reader.complete
    assert reader.topics['/joint_states'].msg_type == 'sensor_msgs/msg/JointState'
    assert reader.topics['/joint_states'].count == 300
    assert reader.topics['/torque_commands'].count == 300
    assert reader.topics['/setpoints'].msg_type == 'std_msgs/msg/Float64MultiArray'


def test_sea_bringup_refuses_a_controller_choice_for_a_k_actuator_scenario(ros_env):
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.bringup', LEG,
                           '--controller', 'ladrc'], capture_output=True, text=True,
                          timeout=120, env=ros_env)
    assert done.returncode == 1
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('sea_bringup: error: --controller'), \
        done.stderr


def test_the_demo_runs_the_leg_and_reports_one_panel_group_per_actuator(tmp_path, ros_env):
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.demo', '--out',
                           str(tmp_path), '--scenario', 'leg_three_actuators', '--duration',
                           '0.8'], capture_output=True, text=True, timeout=300, env=ros_env)
    assert done.returncode == 0, done.stderr
    assert '[K=3] leg_three_actuators' in done.stdout and 'ROS = offline' in done.stdout
    report = tmp_path / 'report' / 'leg_three_actuators'
    assert sorted(p.name for p in (report / 'figures').iterdir()) == \
        ['ankle.png', 'hip.png', 'knee.png']
    text = (report / 'report.md').read_text()
    assert all(name in text for name in ('hip', 'knee', 'ankle'))
    assert '(leg_three_actuators/report.md)' in (tmp_path / 'report' / 'report.md').read_text()
    assert (tmp_path / 'bags' / 'leg_three_actuators' / 'actuators.mcap').stat().st_size > 0
