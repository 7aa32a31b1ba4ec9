"""
Safety latency across processes: the installed executables, real time, a driver that dies.

``controller_node`` (and ``plant_node``) run as separate processes from the venv's ``bin``
(``--ros-args``, this test's ``ROS_DOMAIN_ID`` through ``ros_env``); the test process listens
to the contract's topics and stamps every arrival with its own ``time.monotonic()``, so all
latencies are differences on one clock, measured where a driver would see them.

The honest bound
----------------
After the controller answered its last pair at ``t_s``, its watchdog (a steady timer every
``W = timeout/4``, ``core.safety.watchdog_period``) commands zero torque at the first check
with ``now - t_s > timeout``: in ``(t_s + timeout, t_s + timeout + W]``. Seen from the test,
the gap between the last measurement's arrival and the zero command's arrival adds the
command's DDS delivery, the difference between the measurement's two deliveries (to the
controller and to the test), the watchdog timer's lateness and the processes' wake-ups:
measured up to ~15 ms with two CPU burners on 2 cores. So ``timeout + 2 control periods`` is
an honest bound only where 2 periods cover ``W`` and that slack. At the node's default 1 kHz
(2 ms < W = 12.5 ms) it is not what the node guarantees (``timeout + W`` + DDS is), and at
100 Hz (7.5 ms of slack) a loaded run exceeded it, and so did 50 Hz once (94.8 ms against
90 ms, with two CPU burners and a mutation run beside the suite). Both processes therefore run
at ``RATE`` = 20 Hz: bound 50 ms + 100 ms = 150 ms, of which the node uses at most 62.5 ms by
design, leaving 87.5 ms for DDS and scheduling. The commands give the controller's own
share (its first zero command's arrival minus its last real command's, one DDS path): at
least ``timeout`` (less a few ms of delivery jitter); the zero command carries the stamp of
the last answered pair (so a lockstep plant never takes it as an answer).

The ERROR diagnostic comes at the next ``/diagnostics`` tick after the stale flag is set;
with ``diagnostics_period`` 0.5 s that is at most ``timeout + W + 0.5 s`` after the last
measurement, inside the required 1 s (with the default 1 s period it would not be).

Timer trigger, one encoder dead: the held pair is used while its OLDER sample is at most
``timeout`` old, so control on the stale load angle stops ``timeout`` after the last load
sample (plus a timer period and delivery). The watchdog counts from that last step, so zero
torque follows ``timeout + W`` later: ``2 timeout + W + 2 periods`` in all (212.5 ms here).
"""
import gc
import math
import os
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_helpers import make_executor, spin_until
import pytest
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sea_adrc_ros.ros.msgs import joint_state, stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, DIAGNOSTICS_QOS, SENSOR_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

BIN = os.path.dirname(sys.executable)    # the venv's console scripts (as installed)
RATE = 20.0                              # control and sampling rate [Hz]
PERIOD = 1.0 / RATE                      # [s]
TIMEOUT = 0.05                           # measurement_timeout [s] (the default)
WATCHDOG = TIMEOUT / 4                   # the node's watchdog check period [s]
DIAG_PERIOD = 0.5                        # diagnostics_period [s]
SETPOINT = 0.5                           # spring torque setpoint [N m]: non-zero torque
CONTROLLER_ARGS = ('-p', f'rate:={RATE}', '-p', f'measurement_timeout:={TIMEOUT}',
                   '-p', f'diagnostics_period:={DIAG_PERIOD}', '-p', 'torque_limit:=1.0',
                   '-p', 'publish_estimates:=false',
                   '-p', 'feedforward_cutoff:=40.0')    # [rad/s], below 20 Hz's Nyquist
PLANT_ARGS = ('-p', 'timing:=realtime', '-p', f'rate:={RATE}', '-p', 'publish_truth:=false')
# the test's readers keep everything (best effort / reliable as the contract's writers offer)
DEEP_SENSOR = QoSProfile(depth=1000, reliability=SENSOR_QOS.reliability,
                         durability=SENSOR_QOS.durability)
DEEP_COMMAND = QoSProfile(depth=1000, reliability=COMMAND_QOS.reliability,
                          durability=COMMAND_QOS.durability)
STARTUP = 30.0   # [s] generous: importing python-control on a loaded machine takes seconds


@pytest.fixture(autouse=True)
def no_collector_pauses():
    """
    Keep the test process's garbage collector out of the measured arrival times.

    The monitor stamps each arrival in its callback: late in a full suite, a collection of
    the session's heap in this process (seen: 329 ms) would count against the controller.
    """
    gc.collect()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()


class Monitor(Node):
    """The test's side: every arrival on the contract's topics, with its monotonic time [s]."""

    def __init__(self, context):
        super().__init__('safety_monitor', context=context)
        self.measurements = []   # (arrival [s], topic)
        self.commands = []       # (arrival [s], effort [N m], stamp [ns])
        self.errors = []         # arrival [s] of a stale ERROR status of the controller
        self.statuses = []       # (arrival [s], DiagnosticStatus) of the controller
        for topic in ('motor/joint_state', 'load/joint_state'):
            self.create_subscription(
                JointState, topic,
                lambda msg, topic=topic: self.measurements.append((time.monotonic(), topic)),
                DEEP_SENSOR)
        self.create_subscription(JointState, 'motor/torque_command', self._on_command,
                                 DEEP_COMMAND)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 DIAGNOSTICS_QOS)
        self.setpoint = self.create_publisher(Float64, 'setpoint', SETPOINT_QOS)
        self.setpoint.publish(Float64(data=SETPOINT))   # transient local: reaches late joiners

    def _on_command(self, msg):
        self.commands.append((time.monotonic(), msg.effort[0], stamp_to_ns(msg.header.stamp)))

    def _on_diagnostics(self, msg):
        now = time.monotonic()
        for status in msg.status:
            if status.name.startswith('/controller_node:'):   # the node's full name
                self.statuses.append((now, status))
                if status.level == DiagnosticStatus.ERROR and 'stale' in status.message:
                    self.errors.append(now)

    def nonzero_after(self, t):
        """Arrival times [s] of non-zero commands that arrived after ``t``."""
        return [a for a, tau, _ in self.commands if a > t and tau != 0.0]

    def zero_after(self, t):
        """Arrival times [s] of zero commands that arrived after ``t``."""
        return [a for a, tau, _ in self.commands if a > t and tau == 0.0]

    def stamp_of(self, arrival):
        """Stamp [ns] of the command that arrived at ``arrival`` [s]."""
        return next(stamp for a, _, stamp in self.commands if a == arrival)


class Driver(Node):
    """A hardware-driver stand-in: both encoders at ``RATE`` on a steady timer, same stamp."""

    def __init__(self, context):
        super().__init__('safety_driver', context=context)
        self.load_alive = True
        self.load_sent = []    # send times [s, monotonic] of the load samples
        self.motor_sent = []
        self._motor = self.create_publisher(JointState, 'motor/joint_state', SENSOR_QOS)
        self._load = self.create_publisher(JointState, 'load/joint_state', SENSOR_QOS)
        self.create_timer(PERIOD, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _tick(self):
        stamp_ns = self.get_clock().now().nanoseconds
        self._motor.publish(joint_state(stamp_ns, 'motor_joint', 0.0))
        self.motor_sent.append(time.monotonic())
        if self.load_alive:
            self._load.publish(joint_state(stamp_ns, 'load_joint', 0.0))
            self.load_sent.append(time.monotonic())


def _start(name, env, log, *args):
    """Start the venv's ``name`` executable with ``--ros-args *args``, output to ``log``."""
    out = open(log, 'w')
    try:
        return subprocess.Popen([os.path.join(BIN, name), '--ros-args', *args], env=env,
                                stdout=out, stderr=subprocess.STDOUT)
    finally:
        out.close()   # the child has its own descriptor


def _stop(proc, timeout=10.0):
    """SIGINT (as Ctrl-C), then SIGKILL if it does not end; return the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    return proc.returncode


def _logs(*paths):
    return '\n'.join(f'--- {p}:\n{open(p).read()[-3000:]}' for p in paths if os.path.exists(p))


def _figures(name, **values):
    """Print the measured figures [ms] (``pytest -s`` shows them)."""
    print(f'\n[{name}] ' + ', '.join(f'{k}={1e3 * v:.1f} ms' for k, v in values.items()))


def test_killed_plant_process_gives_zero_torque_error_then_resumes(
        ros_context, ros_env, tmp_path):
    """
    SIGKILL the (real-time) plant process: zero torque, ERROR, and control after a restart.

    Zero torque arrives within ``TIMEOUT + 2 PERIOD`` (150 ms) of the last measurement's
    arrival, an ERROR status within 1 s. A restarted plant is controlled again: the first
    non-zero command answers a pair the new plant sampled (its system-clock stamp, converted
    to our monotonic clock, lies after the restart) and arrives after that sampling instant,
    within a generous 1 s; none of the new plant's samples is rejected. How soon is not the
    controller's to guarantee: it judges staleness by arrival times (a driver's clock need
    not be ours), so a sample the new process sent late, or a delivery the loaded machine
    delayed, is answered on arrival (325 ms from sampling to the command's arrival here, seen
    once beside two CPU burners and a mutation run; 2 ms usually). Discovering the new process
    takes the DDS its own time (seconds, and the controller and the test discover it
    independently), so the time from the restart to control is reported, bounded only by
    ``STARTUP``.
    """
    monitor = Monitor(ros_context)
    ex = make_executor(ros_context)
    ex.add_node(monitor)
    logs = [tmp_path / 'controller.log', tmp_path / 'plant1.log', tmp_path / 'plant2.log']
    controller = _start('controller_node', ros_env, logs[0], *CONTROLLER_ARGS)
    plants = [_start('plant_node', ros_env, logs[1], *PLANT_ARGS)]
    try:
        # running: a closed loop with non-zero torque for 15 periods, and the plant's samples
        # seen here too (the test discovers the plant on its own)
        assert spin_until(ex, lambda: (len(monitor.nonzero_after(0.0)) >= 15
                                       and len(monitor.measurements) >= 10)
                          or controller.poll() is not None, timeout=STARTUP), _logs(*logs)
        assert controller.poll() is None, _logs(*logs)
        plants[0].kill()   # SIGKILL: the driver dies without a word
        plants[0].wait()
        killed = time.monotonic()
        assert spin_until(ex, lambda: monitor.zero_after(killed) and
                          [e for e in monitor.errors if e > killed], timeout=3.0), _logs(*logs)
        spin_until(ex, lambda: False, timeout=2 * WATCHDOG)   # zero commands keep coming
        t_last = max(a for a, _ in monitor.measurements)
        t_zero = min(monitor.zero_after(t_last))
        t_last_control = max(monitor.nonzero_after(0.0))
        t_error = min(e for e in monitor.errors if e > t_last)
        # the controller's share: last answered pair's command -> first zero command, both
        # on the same DDS path (arrival times); the zero carries the last answered stamp
        in_controller = t_zero - t_last_control
        assert monitor.stamp_of(t_zero) == monitor.stamp_of(t_last_control)
        # stale until the restart: no torque but zero after the first zero command
        assert not monitor.nonzero_after(t_zero)

        restarted = time.monotonic()
        plants.append(_start('plant_node', ros_env, logs[2], *PLANT_ARGS))
        assert spin_until(ex, lambda: monitor.nonzero_after(restarted), timeout=STARTUP), \
            _logs(*logs)
        t_resumed = min(monitor.nonzero_after(restarted))
        # the sampling instant of the pair it answers, on our monotonic clock (one host: the
        # plant stamps with the system clock; the offset is read here, seconds from the use)
        offset = time.time() - time.monotonic()
        sampled = 1e-9 * monitor.stamp_of(t_resumed) - offset
        t_seen = min([a for a, _ in monitor.measurements if a > restarted] or [math.nan])

        def healthy():   # reported healthy again, none of the new plant's samples rejected
            return [s for a, s in monitor.statuses
                    if a > t_resumed and s.level != DiagnosticStatus.ERROR]
        assert spin_until(ex, healthy, timeout=3 * DIAG_PERIOD), monitor.statuses[-1]
        values = {kv.key: kv.value for kv in healthy()[0].values}
        assert values['stale'] == 'False', values
        assert values['rejected.motor.old_stamp'] == values['rejected.load.old_stamp'] == '0'
    finally:
        codes = [_stop(p) for p in [controller] + plants]
    assert codes[0] in (0, -signal.SIGINT), _logs(*logs)
    _figures('killed plant', zero_torque_latency=t_zero - t_last,
             zero_torque_in_controller=in_controller, error_latency=t_error - t_last,
             resumption=t_resumed - sampled, restart_to_control=t_resumed - restarted,
             discovery_skew=t_resumed - t_seen)
    assert t_zero - t_last <= TIMEOUT + 2 * PERIOD, (t_zero - t_last, _logs(*logs))
    # minus a little for the two commands' different DDS delays
    assert TIMEOUT - 0.01 < in_controller, in_controller
    assert t_error - t_last <= 1.0, t_error - t_last
    assert restarted < sampled < t_resumed <= sampled + 1.0, (restarted, sampled, t_resumed)


def test_timer_trigger_one_dead_encoder_gives_zero_torque_and_stale(
        ros_context, ros_env, tmp_path):
    """
    Timer trigger, the load encoder dies while the motor encoder keeps publishing.

    The last non-zero command (control on the held, ageing load angle) arrives within
    ``TIMEOUT + 2 PERIOD`` of the last load sample sent, zero torque within
    ``2 TIMEOUT + WATCHDOG + 2 PERIOD`` (see the module docstring), a stale ERROR within 1 s
    while the controller still hears the motor at the full rate, and the load's return
    resumes control.
    """
    monitor = Monitor(ros_context)
    driver = Driver(ros_context)
    ex = make_executor(ros_context)
    ex.add_node(monitor)
    ex.add_node(driver)
    log = tmp_path / 'controller.log'
    controller = _start('controller_node', ros_env, log, *CONTROLLER_ARGS, '-p',
                        'trigger:=timer')
    try:
        assert spin_until(ex, lambda: len(monitor.nonzero_after(0.0)) >= 15
                          or controller.poll() is not None, timeout=STARTUP), _logs(log)
        assert controller.poll() is None, _logs(log)
        driver.load_alive = False
        t_dead = time.monotonic()
        assert spin_until(ex, lambda: monitor.zero_after(t_dead) and
                          len([e for e in monitor.errors if e > t_dead]) >= 2,
                          timeout=3.0), _logs(log)
        t_last_load = driver.load_sent[-1]
        t_last_control = max(monitor.nonzero_after(0.0))
        t_zero = min(monitor.zero_after(t_last_load))
        t_error = min(e for e in monitor.errors if e > t_last_load)
        # the second stale status covers a window without any load sample: motor heard
        status = [s for a, s in monitor.statuses if a > t_error][-1]
        values = {kv.key: kv.value for kv in status.values}
        assert status.level == DiagnosticStatus.ERROR and values['stale'] == 'True'
        assert float(values['load_rate_hz']) == 0.0
        assert float(values['motor_rate_hz']) > RATE / 2, values
        assert not monitor.nonzero_after(t_zero)
        driver.load_alive = True
        t_back = time.monotonic()
        assert spin_until(ex, lambda: monitor.nonzero_after(t_back), timeout=3.0), _logs(log)
        t_resumed = min(monitor.nonzero_after(t_back))
    finally:
        code = _stop(controller)
    assert code in (0, -signal.SIGINT), _logs(log)
    _figures('dead load encoder', last_control=t_last_control - t_last_load,
             zero_torque_latency=t_zero - t_last_load, error_latency=t_error - t_last_load,
             resumption=t_resumed - t_back)
    assert t_last_control - t_last_load <= TIMEOUT + 2 * PERIOD, t_last_control - t_last_load
    assert t_zero - t_last_load <= 2 * TIMEOUT + WATCHDOG + 2 * PERIOD, t_zero - t_last_load
    assert t_error - t_last_load <= 1.0, t_error - t_last_load
    assert t_resumed - t_back <= 0.25, t_resumed - t_back
