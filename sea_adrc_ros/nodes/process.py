"""
A node process's life: executors, spinning, signals, the one ``main()``, lifecycle cleanup.

:func:`run_main` is every node's ``main()`` (create, spin, shut down; SIGINT and SIGTERM end
quietly with exit code 0, bad arguments in one line with 1); :func:`spin_until` is the one
way to drive an executor; the lifecycle helpers work around rclpy 7.1's state machine.
"""
import math
import os
import signal
import sys
import time
from typing import Callable, Optional

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from sea_adrc_ros.core.errors import one_line
from sea_adrc_ros.nodes.ros_args import check_overrides_declared, check_ros_args

__all__ = ['make_executor', 'spin_until', 'run_main', 'Throttle', 'ThrottledLog', 'EXECUTORS',
           'guard_change_state_service', 'destroy_state_machine',
           'release_state_machine_on_shutdown', 'install_sigterm_handler', 'stop_requested']


INF = math.inf


EXECUTORS = ('events', 'single_threaded')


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


class Throttle:
    """
    Allow an action at most once per ``period`` [s] (wall clock); for log throttling.

    :meth:`ready` counts the actions it refuses; :meth:`text` adds that count to the next
    allowed line (``(N more suppressed)``), so a flood is visible without its lines.
    """

    def __init__(self, period: float = 1.0):
        self.period = float(period)
        self._last = -INF
        self.suppressed = 0   # refused since the last allowed action

    def ready(self) -> bool:
        """Return True (and restart the period) if the last allowed action is ``period`` ago."""
        now = time.monotonic()
        if now - self._last >= self.period:
            self._last = now
            return True
        self.suppressed += 1
        return False

    def text(self, text: str) -> Optional[str]:
        """Return ``text`` (with the suppressed count, reset) if :meth:`ready`, else None."""
        if not self.ready():
            return None
        count, self.suppressed = self.suppressed, 0
        if count:
            return f'{text} ({count} more like this suppressed since the last)'
        return text


class ThrottledLog:
    """
    One :class:`Throttle` per key in front of a logger: each repeated line at most once a period.

    ``log(key, text, level)`` logs ``text`` at ``level`` ('info', 'warn', 'error') unless a
    line of the same ``key`` went out less than ``period`` [s] ago; the next line that goes
    out says how many were suppressed.
    """

    def __init__(self, logger, period: float = 2.0):
        self._logger = logger
        self.period = float(period)
        self.throttles = {}

    def log(self, key, text: str, level: str = 'warn') -> bool:
        """Log ``text`` unless throttled; return whether it went out."""
        throttle = self.throttles.get(key)
        if throttle is None:
            throttle = self.throttles[key] = Throttle(self.period)
        line = throttle.text(text)
        if line is None:
            return False
        # one call site per severity: rclpy refuses a call site whose severity changes
        if level == 'error':
            self._logger.error(line)
        elif level == 'info':
            self._logger.info(line)
        else:
            self._logger.warn(line)
        return True
