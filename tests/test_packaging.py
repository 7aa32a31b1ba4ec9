"""
The native ROS path: ``colcon build``, the ament index, and the installed executables.

Builds the package with the venv's colcon into a temporary install space (module fixture),
then does what ``source install/setup.bash; ros2 run sea_adrc_ros <exe>`` does: find the
prefix through the ament index and exec ``lib/sea_adrc_ros/<exe> --ros-args ...``.
"""
import configparser
import os
import subprocess
import sys
import time

from node_helpers import make_executor, Probe, spin_until
import numpy as np
import pytest
from rclpy.qos import QoSProfile
from sea_adrc_ros.ros.msgs import stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PKG = 'sea_adrc_ros'
NODES = ('plant_node', 'controller_node', 'setpoint_node', 'sea_bringup')
CONFIGS = ('plant.yaml', 'controller_force.yaml', 'controller_position.yaml', 'setpoint.yaml')


def _entry_points():
    """Console scripts declared in setup.py (read without running setup())."""
    text = open(os.path.join(ROOT, 'setup.py')).read()
    start = text.index("'console_scripts': [")
    block = text[start:text.index(']', start)]
    return [line.split('=')[0].strip().strip("'") for line in block.splitlines()[1:]
            if '=' in line]


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    """Run ``colcon build`` into a temp dir; return the package's install prefix."""
    base = tmp_path_factory.mktemp('colcon')
    colcon = os.path.join(os.path.dirname(sys.executable), 'colcon')
    cmd = [colcon, '--log-base', str(base / 'log'), 'build', '--base-paths', ROOT,
           '--build-base', str(base / 'build'), '--install-base', str(base / 'install')]
    done = subprocess.run(cmd, cwd=str(base), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return base / 'install' / PKG


def _installed_env(install, env):
    """Return what ``source install/setup.sh`` sets for this package (colcon isolated layout)."""
    env = dict(env)
    site = install / 'lib' / f'python{sys.version_info.major}.{sys.version_info.minor}' \
        / 'site-packages'
    env['AMENT_PREFIX_PATH'] = str(install)
    env['PYTHONPATH'] = os.pathsep.join([str(site)] + [p for p in
                                                       env.get('PYTHONPATH', '').split(
                                                           os.pathsep) if p])
    env['PATH'] = os.pathsep.join([str(install / 'bin'), env.get('PATH', '')])
    return env


def _ros2_run(env, executable, *args):
    """``ros2 run sea_adrc_ros <executable> args`` without ros2cli: ament index -> exec."""
    from ament_index_python.packages import get_package_prefix
    old = os.environ.get('AMENT_PREFIX_PATH')
    os.environ['AMENT_PREFIX_PATH'] = env['AMENT_PREFIX_PATH']
    try:
        prefix = get_package_prefix(PKG)
    finally:
        if old is None:
            del os.environ['AMENT_PREFIX_PATH']
        else:
            os.environ['AMENT_PREFIX_PATH'] = old
    path = os.path.join(prefix, 'lib', PKG, executable)
    assert os.access(path, os.X_OK), path
    return subprocess.Popen([path, *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, cwd=prefix)


def _stop(proc, timeout=10.0):
    if proc.poll() is None:
        proc.send_signal(2)   # SIGINT, like Ctrl-C
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.stdout.read()


def test_setup_cfg_and_package_xml_follow_ament_python():
    cfg = configparser.ConfigParser()
    cfg.read(os.path.join(ROOT, 'setup.cfg'))
    assert cfg['develop']['script_dir'] == f'$base/lib/{PKG}'
    assert cfg['install']['install_scripts'] == f'$base/lib/{PKG}'
    xml = open(os.path.join(ROOT, 'package.xml')).read()
    assert 'format="3"' in xml and '<build_type>ament_python</build_type>' in xml
    assert os.path.exists(os.path.join(ROOT, 'resource', PKG))
    assert set(NODES) <= set(_entry_points())


def test_colcon_install_layout(install):
    for exe in _entry_points():
        assert os.access(install / 'lib' / PKG / exe, os.X_OK), exe
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages' / PKG).exists()
    assert (install / 'share' / PKG / 'package.xml').exists()
    for name in CONFIGS:
        assert (install / 'share' / PKG / 'config' / name).exists(), name
    assert list((install / 'share' / PKG / 'config' / 'scenarios').glob('*.yaml'))


def test_ament_index_finds_the_prefix_and_share(install, ros_env):
    env = _installed_env(install, ros_env)
    code = ('from ament_index_python.packages import get_package_prefix, '
            'get_package_share_directory as s; import sea_adrc_ros.nodes.plant_node as m; '
            f"print(get_package_prefix('{PKG}')); print(s('{PKG}')); print(m.__file__)")
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60, cwd=str(install))
    assert out.returncode == 0, out.stderr
    prefix, share, module = out.stdout.split()
    assert prefix == str(install) and share == str(install / 'share' / PKG)
    assert module.startswith(str(install))     # the installed copy, not the source tree


def test_installed_setpoint_node_publishes_with_params_file(install, ros_env, ros_context):
    env = _installed_env(install, ros_env)
    params = str(install / 'share' / PKG / 'config' / 'setpoint.yaml')
    proc = _ros2_run(env, 'setpoint_node', '--ros-args', '--params-file', params,
                     '-p', 'profile:=0.75')
    try:
        probe = Probe(ros_context)
        got = []
        probe.listen('setpoint', Float64, SETPOINT_QOS, got.append)
        ex = make_executor(ros_context)
        ex.add_node(probe)
        assert spin_until(ex, lambda: got or proc.poll() is not None, timeout=20.0)
        assert got and got[-1].data == 0.75
    finally:
        out = _stop(proc)
    assert proc.returncode in (0, -2), out


def test_installed_plant_and_controller_processes_run_lockstep(install, ros_env, ros_context):
    """Three processes, YAML params files, lockstep over DDS; the plant exits when done."""
    env = _installed_env(install, ros_env)
    config = install / 'share' / PKG / 'config'
    # The probe exists before the processes, and the plant starts only once the probe has
    # discovered the controller's command publisher: the plant starts as soon as a controller
    # connects, and discovery here sometimes takes seconds, so a late probe could miss it all.
    probe = Probe(ros_context)
    commands = []
    # reliable like COMMAND_QOS, but a history deep enough that a busy test process keeps all
    deep = QoSProfile(depth=5000, reliability=COMMAND_QOS.reliability,
                      durability=COMMAND_QOS.durability)
    listener = probe.listen('motor/torque_command', JointState, deep, commands.append)
    ex = make_executor(ros_context)
    ex.add_node(probe)
    controller = _ros2_run(env, 'controller_node', '--ros-args', '--params-file',
                           str(config / 'controller_force.yaml'), '-p',
                           'measurement_timeout:=5.0')
    setpoint = _ros2_run(env, 'setpoint_node', '--ros-args', '--params-file',
                         str(config / 'setpoint.yaml'), '-p', 'profile:=0.2')
    plant = None
    try:
        # matched, not only seen in the graph: a reader the writer has not matched yet loses
        # the reliable, volatile commands (0 of 1500 arrived once when the graph was enough)
        assert spin_until(ex, lambda: listener.get_publisher_count() > 0,
                          timeout=30.0), 'the probe never matched the controller'
        spin_until(ex, lambda: False, timeout=0.2)   # the writer's side of the match
        plant = _ros2_run(env, 'plant_node', '--ros-args', '--params-file',
                          str(config / 'plant.yaml'), '-p', 'duration:=1.5')
    except BaseException:
        for process in (controller, setpoint):
            _stop(process)
        raise
    started = time.monotonic()
    try:
        deadline = time.monotonic() + 60.0
        assert spin_until(ex, lambda: plant.poll() is not None, timeout=60.0), \
            'plant did not finish'
        assert time.monotonic() < deadline
        spin_until(ex, lambda: False, timeout=0.2)   # the last commands in flight
        plant_out = plant.stdout.read()
        # exit code 0 after duration 1.5 s: the lockstep plant got all 1500 answers
        assert plant.returncode == 0, plant_out
        # every command (reliable, matched before the plant existed), one per sample, each
        # stamped with the sample it answers
        stamps = sorted({stamp_to_ns(c.header.stamp) for c in commands})
        assert len(stamps) == 1500, (len(stamps), time.monotonic() - started)
        assert stamps[0] == 0 and stamps[-1] == 1_499_000_000
        assert np.all(np.diff(stamps) == 1_000_000)
        assert any(c.effort[0] != 0.0 for c in commands)
    finally:
        outs = [_stop(p) for p in (controller, setpoint, plant)]
    assert controller.returncode in (0, -2), outs[0]
