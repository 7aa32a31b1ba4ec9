"""Small helpers shared by the nodes: parameter descriptors, spec parsing, spinning, main()."""
import math
import os
import signal
import sys
import time
from typing import Callable, Optional

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
import yaml

__all__ = ['float_descriptor', 'int_descriptor', 'plain_descriptor', 'parse_spec',
           'make_executor', 'spin_until', 'run_main', 'Throttle', 'EXECUTORS',
           'setting_descriptor', 'declare_settings', 'install_sigterm_handler']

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
        try:
            node.declare_parameter(s.name, defaults.get(s.name, s.default_for(mode)),
                                   setting_descriptor(s, mode))
        except InvalidParameterValueException as exc:   # out of the descriptor's range
            raise SettingError(f'{s.name}: {exc}') from None
    values = {s.name: node.get_parameter(s.name).value for s in settings}
    check_values(settings, values, mode)
    return values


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
    while not done():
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


def install_sigterm_handler():
    """
    Make SIGTERM behave like SIGINT (call before ``rclpy.init``).

    rclpy's own handler shuts the context down and then chains to the handler that was
    installed before it; for SIGTERM that is the default action (terminate at once, a bag left
    without its summary). With this handler installed first, SIGTERM raises
    KeyboardInterrupt in the main thread after rclpy's shutdown, and ``run_main`` cleans up.
    """
    signal.signal(signal.SIGTERM, _raise_interrupt)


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
        shutdown).
    sigterm : bool
        SIGTERM ends the work like SIGINT (:func:`install_sigterm_handler`).

    Returns
    -------
    int
        0, or 1 after a one-line error naming the node (no traceback).

    """
    if sigterm:
        install_sigterm_handler()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = make_node()
        executor = make_executor(kind=executor_kind)
        executor.add_node(node)
        if body is None:
            spin_until(executor, lambda: bool(getattr(node, 'finished', False)))
        else:
            body(node, executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # a clear error and exit code 1, no traceback spam
        if node is not None and not node.context.ok():
            pass   # SIGINT/SIGTERM shut the context down under a running call: a clean stop
        else:
            # the node's name, or the executable's when the node could not be built
            name = node.get_name() if node is not None else \
                os.path.basename(sys.argv[0] or 'node')
            print(f'[{name}] error: {exc}', file=sys.stderr, flush=True)
            code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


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
