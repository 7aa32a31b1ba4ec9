"""Small helpers shared by the nodes: parameter descriptors, spec parsing, spinning, main()."""
import math
import os
import signal
import sys
import threading
import time
from typing import Callable, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from sea_adrc_ros.core.errors import one_line
import yaml

__all__ = ['float_descriptor', 'int_descriptor', 'plain_descriptor', 'parse_spec',
           'make_executor', 'spin_until', 'run_main', 'Throttle', 'EXECUTORS',
           'setting_descriptor', 'declare_settings', 'declare_actuator_settings',
           'guard_change_state_service', 'destroy_state_machine',
           'release_state_machine_on_shutdown',
           'install_sigterm_handler', 'apply_realtime', 'parse_cpu_list', 'GcControl',
           'check_ros_args', 'check_overrides_declared', 'stop_requested']

INF = math.inf
EXECUTORS = ('events', 'single_threaded')


def float_descriptor(description: str, lo: float = -INF, hi: float = INF,
                     read_only: bool = False) -> ParameterDescriptor:
    """Build a DOUBLE parameter descriptor with a range ``[lo, hi]`` (inf allowed)."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_DOUBLE, description=description, read_only=read_only,
        floating_point_range=[FloatingPointRange(from_value=float(lo), to_value=float(hi),
                                                 step=0.0)])


def int_descriptor(description: str, lo: int, hi: int,
                   read_only: bool = False) -> ParameterDescriptor:
    """Build an INTEGER parameter descriptor with a range ``[lo, hi]``."""
    return ParameterDescriptor(
        type=ParameterType.PARAMETER_INTEGER, description=description, read_only=read_only,
        integer_range=[IntegerRange(from_value=int(lo), to_value=int(hi), step=1)])


def plain_descriptor(description: str, read_only: bool = False, dynamic_typing: bool = False,
                     additional_constraints: str = '') -> ParameterDescriptor:
    """Build a descriptor without a numeric range (strings, booleans, arrays, typed by default)."""
    return ParameterDescriptor(description=description, read_only=read_only,
                               dynamic_typing=dynamic_typing,
                               additional_constraints=additional_constraints)


def setting_descriptor(setting, mode: str = 'force') -> ParameterDescriptor:
    """
    Build the parameter descriptor of a :class:`~sea_adrc_ros.core.settings.Setting`.

    The description carries the unit and the range text; numbers get the table's static
    range as ``floating_point_range``, strings with choices ``additional_constraints``.
    """
    unit = f' [{setting.unit}]' if setting.unit else ''
    text = setting.range_text(mode).replace('\\|', '|')
    description = f'{setting.description}{unit}' + (f'; {text}' if text else '')
    if setting.used_by:
        description += f' ({setting.used_by})'
    if setting.kind == 'float':
        lo, hi = setting.descriptor_range
        return float_descriptor(description, lo, hi, read_only=setting.read_only)
    if setting.kind == 'int':
        return int_descriptor(description, int(setting.minimum), int(setting.maximum),
                              read_only=setting.read_only)
    return plain_descriptor(description, read_only=setting.read_only,
                            dynamic_typing=setting.kind == 'spec',
                            additional_constraints=text if setting.choices else '')


def _empty_array(kind):
    # a statically typed, uninitialised parameter (an override still sets it): rclpy infers
    # BYTE_ARRAY from [] and refuses a ParameterValue default
    from rclpy.parameter import Parameter
    return Parameter.Type.STRING_ARRAY if kind == 'strings' else Parameter.Type.DOUBLE_ARRAY


def _value(node, name):
    from rclpy.exceptions import ParameterUninitializedException
    try:
        return node.get_parameter(name).value
    except ParameterUninitializedException:
        return None


def declare_settings(node, settings, mode: str = 'force', defaults=None) -> dict:
    """
    Declare every setting on ``node`` with its descriptor and default (or ``defaults``).

    Returns ``{name: value}`` as given (parameter overrides, ``--params-file``), checked
    against the table: a bad value raises ``SettingError`` naming it.
    """
    from rclpy.exceptions import InvalidParameterValueException
    from sea_adrc_ros.core.settings import check_values, SettingError
    defaults = defaults or {}
    for s in settings:
        value = defaults.get(s.name, s.node_default_for(mode))
        if isinstance(value, (list, tuple)) and not value:
            # rclpy infers BYTE_ARRAY from an empty list: give the array type instead
            value = _empty_array(s.kind)
        try:
            node.declare_parameter(s.name, value, setting_descriptor(s, mode))
        except InvalidParameterValueException as exc:   # out of the descriptor's range
            raise SettingError(f'{s.name}: {exc}') from None
    values = {}
    for s in settings:
        value = _value(node, s.name)
        values[s.name] = [] if value is None and s.kind in ('strings', 'floats') else value
    check_values(settings, values, mode)
    return values


def declare_actuator_settings(node, actuator: str, settings, mode: str = 'force') -> dict:
    """
    Declare ``<actuator>.<setting>`` for every setting: one actuator's own values (K form).

    Each is declared *not set* (dynamically typed, the table's descriptor and range
    otherwise), so an actuator without its own value takes the node-level one, also after a
    runtime change of the node-level parameter.

    Returns
    -------
    dict
        ``{setting name: own value}`` for the settings given for this actuator (parameter
        overrides, ``--params-file``), checked against the table: a bad value raises
        ``SettingError`` naming ``<actuator>.<setting>``.

    """
    from rclpy.exceptions import InvalidParameterValueException
    from sea_adrc_ros.core.settings import SettingError
    own = {}
    for s in settings:
        name = f'{actuator}.{s.name}'
        descriptor = setting_descriptor(s, mode)
        descriptor.dynamic_typing = True
        descriptor.description = f'{actuator}: {descriptor.description} (unset: the ' \
            f'node-level {s.name})'
        try:
            node.declare_parameter(name, None, descriptor)
        except InvalidParameterValueException as exc:   # out of the descriptor's range
            raise SettingError(f'{name}: {exc}') from None
        value = node.get_parameter(name).value
        if value is None:
            continue
        try:
            s.check(value, mode)
        except SettingError as exc:
            raise SettingError(f'{actuator}.{exc}') from None
        own[s.name] = value
    return own


def guard_change_state_service(node):
    """
    Make a lifecycle node answer an impossible transition request with ``success=False``.

    rclpy 7.1's ``change_state`` service lets rcl's "Transition is not registered" error
    (e.g. ``activate`` while unconfigured) escape the service callback, which ends the
    executor's spin: one bad ``ros2 lifecycle set`` would stop the controller. ``node`` has a
    ``lifecycle_state`` attribute (named in the warning).
    """
    service = node._service_change_state
    handle = service.callback

    def guarded(request, response):
        try:
            return handle(request, response)
        except RuntimeError as exc:       # rclpy's RCLError
            node.get_logger().warn(f'lifecycle transition {request.transition.id} '
                                   f'{request.transition.label!r} refused in state '
                                   f'{node.lifecycle_state}: {" ".join(str(exc).split())}')
            response.success = False
            return response
    service.callback = guarded


def destroy_state_machine(node):
    """
    Destroy a lifecycle node's state machine after ``destroy_node`` (rclpy 7.1 does not).

    rclpy's ``LifecycleNode.destroy_node`` leaves its ``LifecycleStateMachine`` alive, which
    holds the node's handle, so the node, and with the last node the context's DDS
    participant, is never destroyed: the process stays on the domain until it exits.
    """
    machine = getattr(node, '_state_machine', None)
    if machine is not None:
        machine.destroy_when_not_in_use()


def release_state_machine_on_shutdown(node):
    """
    Destroy a lifecycle node's state machine when its context shuts down, destroyed or not.

    A lifecycle node that is never destroyed (a failed construction, a node garbage
    collected without ``destroy_node``) would otherwise keep its node handle, and the
    context's DDS participant, for the life of the process (see
    :func:`destroy_state_machine`). The callback holds the machine, not the node.
    """
    machine = node._state_machine
    node.context.on_shutdown(lambda: machine.destroy_when_not_in_use())


def parse_spec(value):
    """
    Parse a profile or structured parameter value -> Python object.

    Numbers pass through; a string is parsed as YAML (JSON is YAML), so
    ``-p load_torque:="{type: step, time: 1.0, final: 0.1}"`` and a quoted string in a params
    file both work. An empty string or ``'none'`` means no profile (``None``).

    Raises
    ------
    ValueError
        If the string is not valid YAML.

    """
    if isinstance(value, bool):
        raise ValueError(f'a profile cannot be a boolean ({value!r})')
    if isinstance(value, (int, float)):
        return float(value)
    if isinstance(value, str):
        text = value.strip()
        if text.lower() in ('', 'none', 'null', '~'):
            return None
        try:
            return yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f'not valid YAML/JSON: {exc}') from None
    if isinstance(value, (list, tuple)):
        return [float(v) for v in value]
    raise ValueError(f'cannot interpret {value!r} as a profile spec')


def make_executor(context=None, kind: str = 'events'):
    """
    Create an executor for our nodes.

    ``'events'`` is ``rclpy.experimental.EventsExecutor`` (about 4x faster per callback here);
    drive it with :func:`spin_until` (``spin_once``), never with its ``spin()``, which
    busy-loops in rclpy 7.1. ``'single_threaded'`` is the classic ``SingleThreadedExecutor``.
    """
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor(context=context)
    if kind == 'single_threaded':
        return SingleThreadedExecutor(context=context)
    raise ValueError(f'executor must be one of {EXECUTORS}, got {kind!r}')


def spin_until(executor, done: Callable[[], bool], timeout: Optional[float] = None,
               period: float = 0.05) -> bool:
    """
    Spin ``executor`` until ``done()`` is true or ``timeout`` [s, wall] passes.

    The one wait-until-ready loop of the package. Without an executor (``None``) it sleeps
    ``period`` between checks. Returns ``done()``. Exceptions raised in callbacks propagate.
    """
    deadline = None if timeout is None else time.monotonic() + timeout
    context = executor.context if hasattr(executor, 'context') else None
    while not done() and not stop_requested():
        if deadline is not None and time.monotonic() >= deadline:
            break
        if context is not None and not context.ok():
            break
        if executor is None:
            time.sleep(period)
        else:
            executor.spin_once(timeout_sec=period)
    return done()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


_stop = {'requested': False, 'hooks': []}


def _request_stop(signum, frame):
    """First SIGINT/SIGTERM: ask the loops (and the node's ``stop()``) to stop; second: now."""
    if _stop['requested']:
        raise KeyboardInterrupt
    _stop['requested'] = True
    for hook in _stop['hooks']:
        hook()


def stop_requested() -> bool:
    """Whether SIGINT or SIGTERM asked this process to stop (:func:`run_main` as main)."""
    return _stop['requested']


def install_sigterm_handler():
    """
    Make SIGTERM behave like SIGINT (call before ``rclpy.init``).

    rclpy's own handler shuts the context down and then chains to the handler that was
    installed before it; for SIGTERM that is the default action (terminate at once, a bag left
    without its summary). With this handler installed first, SIGTERM raises
    KeyboardInterrupt in the main thread after rclpy's shutdown, and ``run_main`` cleans up.
    """
    signal.signal(signal.SIGTERM, _raise_interrupt)


def _check_override(rule: str):
    name, sep, value = rule.partition(':=')
    if not sep or not name:
        raise ValueError(f'-p {rule!r}: a parameter override is NAME:=VALUE')
    try:
        parsed = yaml.safe_load(value) if value.strip() else ''
    except yaml.YAMLError as exc:
        raise ValueError(f'-p {rule!r}: the value is not valid YAML '
                         f'({" ".join(str(exc).split())})') from None
    items = parsed if isinstance(parsed, list) else [parsed]
    if any(isinstance(v, (dict, list)) for v in items) or \
            isinstance(parsed, list) and len({type(v) for v in parsed}) > 1:
        raise ValueError(
            f'-p {rule!r}: a ROS parameter value is a scalar or a list of scalars of one type; '
            'pass a profile or list of profiles as a quoted string: '
            f"-p {name}:=\"'{value}'\"")


def _flatten(prefix, tree):
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _flatten(f'{prefix}.{key}' if prefix else str(key), value)
    else:
        yield prefix


def check_ros_args(args) -> dict:
    """
    Check the ``--ros-args`` of a command line before ``rclpy.init`` sees them.

    rcl rejects a bad ``-p`` value or a missing ``--params-file`` with a log line and a
    traceback; this names the argument and what is wrong in one ``ValueError`` line instead.
    Only ``-p``/``--param`` and ``--params-file`` are checked; the rest is left to rcl.

    Returns
    -------
    dict
        ``{node name or '/**': set of parameter names}`` that the command line sets
        (``-p`` names count for every node), for :func:`check_overrides_declared`.

    """
    names = {}
    argv = list(args if args is not None else sys.argv)
    in_ros_args = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg in ('-p', '--param', '--params-file'):
            if i + 1 >= len(argv):
                raise ValueError(f'{arg} needs a value')
            value = argv[i + 1]
            if arg == '--params-file':
                try:
                    with open(value) as stream:
                        document = yaml.safe_load(stream)
                except OSError as exc:
                    raise ValueError(f'--params-file {value}: {exc.strerror}') from None
                except yaml.YAMLError as exc:
                    raise ValueError(f'--params-file {value}: not valid YAML '
                                     f'({" ".join(str(exc).split())})') from None
                if not isinstance(document, dict):
                    raise ValueError(f'--params-file {value}: not a parameters file '
                                     '(expected NODE: {ros__parameters: {...}})')
                for node_name, section in document.items():
                    if isinstance(section, dict) and \
                            isinstance(section.get('ros__parameters'), dict):
                        key = WILDCARD_FILE if str(node_name) in ('/**', '**') \
                            else str(node_name)
                        names.setdefault(key, set()).update(
                            _flatten('', section['ros__parameters']))
            else:
                _check_override(value)
                rule = value.partition(':=')[0]
                node_name, sep, param = rule.rpartition(':')
                names.setdefault(node_name if sep else '/**', set()).add(param)
            i += 1
        i += 1
    return names


#: Parameters every rclpy node declares itself.
RCLPY_PARAMETERS = {'use_sim_time', 'start_type_description_service'}
#: Key of :func:`check_ros_args`' result for a params file's ``/**`` section (shared by all
#: nodes of a launch, so a name another node owns is only a WARN there).
WILDCARD_FILE = '/** (params file)'


def check_overrides_declared(node, names: dict) -> None:
    """
    Raise ``ValueError`` naming the parameters the command line sets but ``node`` lacks.

    rclpy ignores an override of a parameter a node does not declare, so a typo
    (``-p torque_limt:=0.5``) would run with the default silently; this makes it an error
    for ``-p`` and for a params-file section named after the node. Names in a params file's
    ``/**`` section that the node lacks are a WARN (such a file may serve several nodes).
    ``names`` is :func:`check_ros_args`' result; sections for other nodes are skipped.
    """
    full = node.get_fully_qualified_name()
    declared = set(node.list_parameters([], 0).names) | RCLPY_PARAMETERS   # depth 0: all
    strict = set()
    for key, params in names.items():
        if key in ('/**', node.get_name(), full, full.lstrip('/')):
            strict |= params
    unknown = sorted(strict - declared)
    if unknown:
        raise ValueError(f'unknown parameter(s) {", ".join(unknown)} (not declared by '
                         f'{node.get_name()}; see docs/ros.md)')
    shared = sorted(names.get(WILDCARD_FILE, set()) - declared)
    if shared:
        node.get_logger().warn(f'params file /** sets parameter(s) this node does not have, '
                               f'ignored: {", ".join(shared)}')


def run_main(make_node: Callable, args=None, executor_kind: str = 'events',
             body: Optional[Callable] = None, sigterm: bool = True) -> int:
    """
    Run the one standard ``main()`` of every node: init, create, work, clean up.

    Parameters
    ----------
    make_node : callable
        Returns the node (created after ``rclpy.init``).
    args : list of str, optional
        Command line for ``rclpy.init`` (``--ros-args ...``).
    executor_kind : str
        See :func:`make_executor`.
    body : callable(node, executor), optional
        The work (default: spin until the node's ``finished`` attribute is true, or until
        shutdown). A node's ``error`` attribute, if set, is then reported like an exception
        (a callback records a fatal error there instead of raising it inside the executor,
        which would log it as FATAL with a traceback).
    sigterm : bool
        Run as a process's main: SIGINT and SIGTERM only *request* a stop
        (:func:`stop_requested`; every :func:`spin_until` loop ends at its next check, within
        ``period``, and a node's own loop through its ``stop()`` method, if it has one), then
        the node is destroyed and rclpy shut down, so no callback runs on a
        shut-down context (rclpy's own handlers shut the context down under running callbacks,
        which the executor logs as FATAL). A second signal raises KeyboardInterrupt at once.
        False (in-process tests): rclpy's default signal handling.

    Returns
    -------
    int
        0, or 1 after a one-line error naming the node (no traceback).

    """
    handlers = None
    if sigterm:
        from rclpy.signals import SignalHandlerOptions
        _stop['requested'] = False
        signal.signal(signal.SIGINT, _request_stop)
        signal.signal(signal.SIGTERM, _request_stop)
        handlers = SignalHandlerOptions.NO
    program = os.path.basename((args or sys.argv or ['node'])[0] or 'node')
    try:
        overrides = check_ros_args(args)
        rclpy.init(args=args, signal_handler_options=handlers)
    except (ValueError, RuntimeError) as exc:    # rclpy's RCLError is a RuntimeError
        print(f'{program}: error: {one_line(exc)}', file=sys.stderr, flush=True)
        return 1
    node = executor = None
    code = 0
    try:
        node = make_node()
        if sigterm and callable(getattr(node, 'stop', None)):
            _stop['hooks'] = [node.stop]    # a node with its own loop (replay) ends it too
        check_overrides_declared(node, overrides)
        executor = make_executor(kind=executor_kind)
        executor.add_node(node)
        if body is None:
            spin_until(executor, lambda: bool(getattr(node, 'finished', False)))
        else:
            body(node, executor)
        if getattr(node, 'error', None) is not None:
            raise node.error        # a failure a callback recorded (not raised in it)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a clear error and exit code 1, no traceback spam
        if node is not None and not node.context.ok():
            pass   # SIGINT/SIGTERM shut the context down under a running call: a clean stop
        else:
            # the node's name, or the executable's when the node could not be built
            name = node.get_name() if node is not None else program
            print(f'{name}: error: {one_line(exc)}', file=sys.stderr, flush=True)
            code = 1
    finally:
        # executor first, then the node, then rclpy: the events executor must not outlive
        # the entities it waits on (a heap corruption at exit was seen otherwise)
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


def parse_cpu_list(value) -> set:
    """
    Parse a CPU list into a set of CPU numbers; empty -> empty set (any CPU).

    ``value`` is a number (``1``), a list of numbers (``[0, 2]``) or a string (``'0,2-3'``):
    what ``-p cpu_affinity:=...`` gives with each spelling.
    """
    if isinstance(value, bool):
        raise ValueError(f'cpu_affinity must be CPU numbers, got {value!r}')
    if isinstance(value, int):
        value = str(value)
    elif isinstance(value, (list, tuple)):
        value = ','.join(str(v) for v in value)
    text = str(value)
    cpus = set()
    for part in filter(None, (p.strip() for p in text.split(','))):
        lo, _, hi = part.partition('-')
        try:
            first, last = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"cpu_affinity must be CPU numbers like '1' or '0,2-3', "
                             f'got {text!r}') from None
        if first < 0 or last < first:
            raise ValueError(f'cpu_affinity: bad CPU range {part!r}')
        cpus.update(range(first, last + 1))
    return cpus


def real_time_threads() -> int:
    """
    Count the other threads of this process that run at SCHED_FIFO or SCHED_RR.

    :func:`apply_realtime` raises only the calling thread; threads at a real-time policy
    before it were started so (inherited from a parent under ``chrt -f``, for instance).
    0 where ``/proc`` cannot tell.
    """
    own = threading.get_native_id()
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        return 0
    count = 0
    for tid in threads:
        try:
            if tid != own and os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
                count += 1
        except OSError:
            pass                                 # the thread ended meanwhile
    return count


def apply_realtime(logger, priority: int = 0, lock_memory: bool = False,
                   cpu_affinity='') -> dict:
    """
    Apply the real-time options to this process; a refusal by the OS is a WARN, not an error.

    Parameters
    ----------
    logger : rclpy logger
        Where the WARN lines go.
    priority : int
        SCHED_FIFO priority 1-99 (0: leave the scheduler alone).
    lock_memory : bool
        ``mlockall(MCL_CURRENT | MCL_FUTURE)`` through libc.
    cpu_affinity : str, int or list of int
        CPU list (:func:`parse_cpu_list`); empty: leave it.

    Returns
    -------
    dict
        ``{option: 'on' | 'off' | 'refused: REASON'}`` for the configuration and diagnostics.

    """
    applied = {'realtime_priority': 'off', 'lock_memory': 'off', 'cpu_affinity': 'off'}
    cpus = parse_cpu_list(cpu_affinity)
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
            applied['cpu_affinity'] = ','.join(map(str, sorted(cpus)))
        except OSError as exc:
            applied['cpu_affinity'] = f'refused: {exc.strerror or exc}'
            logger.warn(f'cpu_affinity {cpu_affinity!r} refused by the OS: {exc}')
    if lock_memory:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        mcl_current, mcl_future = 1, 2           # <sys/mman.h> on Linux
        if libc.mlockall(mcl_current | mcl_future) == 0:
            applied['lock_memory'] = 'on'
        else:
            reason = os.strerror(ctypes.get_errno())
            applied['lock_memory'] = f'refused: {reason}'
            logger.warn(f'lock_memory: mlockall refused by the OS ({reason}); raise the '
                        'memlock limit (ulimit -l) or run with CAP_IPC_LOCK')
    inherited = real_time_threads()
    if inherited:
        logger.warn(f'{inherited} other thread(s) of this process already run at a real-time '
                    'policy (started under chrt -f?): with the DDS threads at real-time priority '
                    'a busy-waiting executor can starve them under load; start the node at '
                    'SCHED_OTHER and set realtime_priority instead')
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            applied['realtime_priority'] = f'SCHED_FIFO {int(priority)}'
        except (OSError, AttributeError) as exc:
            applied['realtime_priority'] = f'refused: {getattr(exc, "strerror", None) or exc}'
            logger.warn(f'realtime_priority {priority}: SCHED_FIFO refused by the OS ({exc}); '
                        'set an rtprio limit (/etc/security/limits.conf) or CAP_SYS_NICE')
    return applied


class GcControl:
    """
    Keep Python's garbage collector out of the hot callbacks.

    :meth:`start` (after the node is built) moves every object built so far out of the
    collector's reach (``gc.freeze``) and disables automatic collection; the node calls
    :meth:`collect` at a safe point (its diagnostics tick), which runs the young generations.
    :meth:`stop` gives automatic collection back, and the frozen objects with it
    (``gc.unfreeze``), once the last node of the process that started it stops: several nodes
    in one process (a bringup, the tests) share the one collector.
    """

    _users = 0    # started, not yet stopped, in this process

    def __init__(self, enabled: bool = True):
        self.enabled = bool(enabled)
        self.collections = 0
        self._started = False

    def start(self):
        """Freeze what exists and disable automatic collection (no-op when disabled)."""
        if self.enabled and not self._started:
            import gc
            gc.collect()
            gc.freeze()
            gc.disable()
            self._started = True
            GcControl._users += 1

    def collect(self):
        """Collect the young generations now (a safe point)."""
        if self.enabled:
            import gc
            gc.collect(1)
            self.collections += 1

    @classmethod
    def release_all(cls):
        """Give automatic collection and the frozen objects back now, whoever started it."""
        import gc
        cls._users = 0
        gc.unfreeze()
        gc.enable()

    def stop(self):
        """Give automatic collection (and the frozen objects) back after the last user."""
        if self._started:
            self._started = False
            GcControl._users -= 1
            if GcControl._users <= 0:
                GcControl._users = 0
                import gc
                gc.unfreeze()   # frozen objects are never collected: a node would live on
                gc.enable()


class Throttle:
    """Allow an action at most once per ``period`` [s] (wall clock); for log throttling."""

    def __init__(self, period: float = 1.0):
        self.period = float(period)
        self._last = -INF

    def ready(self) -> bool:
        """Return True (and restart the period) if the last allowed action is ``period`` ago."""
        now = time.monotonic()
        if now - self._last >= self.period:
            self._last = now
            return True
        return False
