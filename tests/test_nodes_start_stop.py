"""
Clean start and stop of every node as a process (issue 8 item 7), and the driver template.

Each executable starts with one INFO line describing its configuration, and ends on SIGINT
or SIGTERM with exit code 0 and neither a traceback nor a FATAL line, while it is working
(plant and controller in a closed loop, so callbacks are running when the signal comes).
A bad ``-p`` value, an undeclared parameter or a missing params file ends it with one line
and exit code 1.
"""
import importlib.util
import os
import signal
import subprocess
import sys
import time

from node_helpers import make_executor, spin_until
import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.controller_node import ControllerNode

BIN = os.path.dirname(sys.executable)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TEMPLATE = os.path.join(ROOT, 'examples', 'sea_driver_template.py')
STARTUP = 30.0


def _start(argv, env, tmp_path, name):
    log = open(tmp_path / f'{name}.log', 'w+')
    return subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT, text=True,
                            cwd=tmp_path), log


def _wait_for(log, text, timeout=STARTUP):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        log.seek(0)
        content = log.read()
        if text in content:
            return content
        time.sleep(0.05)
    log.seek(0)
    raise AssertionError(f'{text!r} not in the log within {timeout} s:\n{log.read()}')


def _stop(process, log, sig):
    process.send_signal(sig)
    code = process.wait(timeout=20)
    log.seek(0)
    return code, log.read()


@pytest.fixture(scope='module')
def recorded_bag(tmp_path_factory):
    """Record a short lockstep run with the recorder (for replay_node)."""
    from conftest import next_domain_id
    from sea_adrc_ros.core.scenario import load_scenario
    from sea_adrc_ros.tools.bringup import run_ros_scenario
    bag = tmp_path_factory.mktemp('bag') / 'run.mcap'
    run_ros_scenario(load_scenario('config/scenarios/force_nominal.yaml'), 'ladrc',
                     duration=0.5, record=str(bag), domain_id=next_domain_id())
    return bag


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_every_node_logs_its_configuration_and_stops_cleanly_while_working(tmp_path, ros_env,
                                                                           sig, recorded_bag):
    commands = {
        'plant_node': [f'{BIN}/plant_node', '--ros-args', '-p', 'timing:=realtime',
                       '-p', 'rate:=200.0', '-p',
                       "load_torque:='{type: sine, amplitude: 4.0, frequency: 3.0}'"],
        'controller_node': [f'{BIN}/controller_node', '--ros-args', '-p', 'rate:=200.0',
                            '-p', 'feedforward_cutoff:=40.0', '-p', 'diagnostics_period:=0.1'],
        'setpoint_node': [f'{BIN}/setpoint_node', '--ros-args', '-p',
                          "profile:='{type: step, time: 0.5, initial: 0.0, final: 0.5}'"],
        'recorder_node': [f'{BIN}/recorder_node', '--ros-args', '-p',
                          f'output:={tmp_path / "run.mcap"}'],
        'replay_node': [f'{BIN}/replay_node', '--ros-args', '-p', f'bag:={recorded_bag}',
                        '-p', 'loop:=true', '-p', 'topics:=[/setpoint, /diagnostics]'],
    }
    first_lines = {'plant_node': 'realtime SEA plant at 200 Hz',
                   'controller_node': 'force controller at 200 Hz',
                   'setpoint_node': 'setpoint profile',
                   'recorder_node': 'record',
                   'replay_node': 'replay'}
    started = {}
    try:
        for name, argv in commands.items():
            started[name] = _start(argv, ros_env, tmp_path, name)
        for name, (_, log) in started.items():
            _wait_for(log, first_lines[name])
        # working: the controller answers the plant (its diagnostics count steps)
        _wait_for(started['controller_node'][1], 'active: soft engage')
        time.sleep(1.5)
    finally:
        results = {name: _stop(p, log, sig) for name, (p, log) in started.items()}
    for name, (code, text) in results.items():
        assert code == 0, f'{name} exit code {code}:\n{text}'
        assert 'Traceback' not in text and 'FATAL' not in text, f'{name}:\n{text}'
    assert (tmp_path / 'run.mcap').stat().st_size > 0


@pytest.mark.parametrize('argv, message', [
    (['-p', 'rate:=abc'], "error: Trying to set parameter 'rate' to 'abc'"),
    (['-p', 'torque_limt:=0.5'], 'error: unknown parameter(s) torque_limt'),
    (['-p', 'load_torque:={type: step}'], 'a ROS parameter value is a scalar or a list'),
    (['--params-file', '/nonexistent/params.yaml'],
     'error: --params-file /nonexistent/params.yaml: No such file or directory'),
], ids=['wrong-type', 'undeclared', 'mapping', 'missing-params-file'])
def test_a_bad_command_line_is_one_line_and_exit_code_one(ros_env, argv, message):
    run = subprocess.run([f'{BIN}/controller_node', '--ros-args', *argv], env=ros_env,
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 1
    errors = [line for line in run.stderr.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1 and message in errors[0], run.stderr
    assert 'Traceback' not in run.stderr + run.stdout


def _template():
    spec = importlib.util.spec_from_file_location('sea_driver_template', TEMPLATE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_driver_template_closes_the_loop_and_its_watchdog_zeroes_the_torque(ros_context):
    """The template against the controller (both state topics remapped onto /joint_states)."""
    template = _template()
    rate = 200.0
    driver = template.SeaDriver(context=ros_context, parameter_overrides=[
        Parameter('rate', value=rate), Parameter('command_timeout', value=0.05)])
    controller = ControllerNode(context=ros_context, cli_args=[
        '--ros-args', '-r', 'motor/joint_state:=/joint_states',
        '-r', 'load/joint_state:=/joint_states'], parameter_overrides=[
        Parameter('motor_joint', value='sea_motor'), Parameter('load_joint', value='sea_load'),
        Parameter('rate', value=rate), Parameter('feedforward_cutoff', value=40.0)])
    ex = make_executor(ros_context)
    ex.add_node(driver)
    ex.add_node(controller)
    try:
        assert spin_until(ex, lambda: driver.commands >= 200, timeout=30.0)
        assert controller.rejected_total == 0            # one message with both joints
        assert controller.steps >= 200
        controller.set_parameters([Parameter('stop_ramp_time', value=0.0)])
        ex.remove_node(controller)                       # the controller dies
        controller.destroy_node()
        zeros_before = driver.watchdog_zeros
        assert spin_until(ex, lambda: driver.watchdog_zeros > zeros_before, timeout=5.0)
        assert driver.hardware[0].torque == 0.0
    finally:
        ex.shutdown()
        driver.destroy_node()


def test_the_driver_templates_k_form_is_controlled_per_actuator(ros_context):
    """One /joint_states with six joints; each actuator follows its own setpoint."""
    from sea_adrc_ros.ros.qos import SETPOINT_QOS
    from std_msgs.msg import Float64MultiArray
    from node_helpers import Probe

    template = _template()
    rate, names = 200.0, ['hip', 'knee', 'ankle']
    driver = template.SeaDriver(context=ros_context, parameter_overrides=[
        Parameter('rate', value=rate), Parameter('actuators', value=names)])
    controller = ControllerNode(context=ros_context, cli_args=[
        '--ros-args', '-r', 'joint_states:=/joint_states'], parameter_overrides=[
        Parameter('actuators', value=names), Parameter('mode', value='position'),
        Parameter('ankle.mode', value='force'), Parameter('rate', value=rate),
        Parameter('feedforward_cutoff', value=40.0), Parameter('torque_limit', value=5.0),
        Parameter('torque_rate_limit', value=1000.0)])
    assert isinstance(controller, ControllerNode)
    probe = Probe(ros_context)
    setpoints = probe.publisher('setpoints', Float64MultiArray, SETPOINT_QOS)
    ex = make_executor(ros_context)
    for node in (driver, controller, probe):
        ex.add_node(node)
    try:
        # hip +0.2 rad, knee -0.1 rad (load angles), ankle 0.5 N m of spring torque
        setpoints.publish(Float64MultiArray(data=[0.2, -0.1, 0.5]))
        assert spin_until(ex, lambda: controller.has_setpoint, timeout=10.0)
        assert spin_until(ex, lambda: driver.samples >= int(2.0 * rate), timeout=60.0)
        assert controller.rejected_total == 0
        assert all(a.steps > 100 for a in controller.actuators)
        hip, knee, ankle = (hw.plant for hw in driver.hardware)
        assert abs(hip.x[1] - 0.2) < 0.05 and abs(knee.x[1] + 0.1) < 0.05, (hip.x, knee.x)
        p = ankle.params
        spring = p.k * (ankle.x[0] / p.N - ankle.x[1])
        assert abs(spring - 0.5) < 0.1, spring
        ex.shutdown()                                    # the controller dies
        controller.destroy_node()
        ex = make_executor(ros_context)      # (an events executor may hold its queued events)
        ex.add_node(driver)
        zeros_before = driver.watchdog_zeros
        assert spin_until(ex, lambda: driver.watchdog_zeros >= zeros_before + 3, timeout=5.0)
        assert [hw.torque for hw in driver.hardware] == [0.0, 0.0, 0.0]
    finally:
        ex.shutdown()
        driver.destroy_node()
        probe.destroy_node()


def test_the_driver_template_runs_as_a_process_and_stops_cleanly(tmp_path, ros_env):
    driver, log = _start([sys.executable, TEMPLATE, '--ros-args', '-p', 'rate:=100.0'],
                         ros_env, tmp_path, 'driver')
    try:
        _wait_for(log, 'SEA driver at 100 Hz')
    finally:
        code, text = _stop(driver, log, signal.SIGINT)
    assert code == 0 and 'Traceback' not in text, text


def test_real_time_options_are_applied_and_a_refusal_is_a_warn(tmp_path, ros_env):
    """SCHED_FIFO is applied (root here); a CPU that does not exist is refused with a WARN."""
    plant, log = _start([f'{BIN}/plant_node', '--ros-args', '-p', 'timing:=realtime',
                         '-p', 'rate:=50.0', '-p', 'realtime_priority:=10',
                         '-p', 'lock_memory:=true', '-p', 'cpu_affinity:=4095'],
                        ros_env, tmp_path, 'plant_rt')
    try:
        text = _wait_for(log, 'realtime SEA plant at 50 Hz')
        policy = os.sched_getscheduler(plant.pid)
        priority = os.sched_getparam(plant.pid).sched_priority
        task = f'/proc/{plant.pid}/task'
        dds = {os.sched_getscheduler(int(t)) for t in os.listdir(task)
               if open(f'{task}/{t}/comm').read().startswith('dds.')}
    finally:
        code, text = _stop(plant, log, signal.SIGINT)
    assert code == 0, text
    assert (policy, priority) == (os.SCHED_FIFO, 10)
    # the executor's thread (and the threads it starts later) only: the DDS threads, created
    # with the node before the option is applied, stay SCHED_OTHER (with them at SCHED_FIFO
    # too, two busy-waiting events executors livelocked the 2-core machine; docs/ros.md)
    assert dds == {os.SCHED_OTHER}, dds
    assert "'realtime_priority': 'SCHED_FIFO 10'" in text and "'lock_memory': 'on'" in text
    warns = [line for line in text.splitlines() if '[WARN]' in line]
    assert len(warns) == 1 and 'cpu_affinity 4095 refused by the OS' in warns[0], text


def test_a_node_started_under_a_real_time_policy_warns(tmp_path, ros_env):
    """Started under ``chrt -f`` every thread inherits SCHED_FIFO: the node says so (a WARN)."""
    log = open(tmp_path / 'plant_chrt.log', 'w+')
    plant = subprocess.Popen(
        [f'{BIN}/plant_node', '--ros-args', '-p', 'timing:=realtime', '-p', 'rate:=50.0',
         '-p', 'realtime_priority:=10'], env=ros_env, stdout=log, stderr=subprocess.STDOUT,
        text=True, cwd=tmp_path,
        preexec_fn=lambda: os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(10)))
    try:
        _wait_for(log, 'realtime SEA plant at 50 Hz')
    finally:
        code, text = _stop(plant, log, signal.SIGINT)
    assert code == 0, text
    warns = [line for line in text.splitlines() if '[WARN]' in line]
    assert len(warns) == 1 and 'already run at a real-time policy (started under chrt -f?)' \
        in warns[0], text
