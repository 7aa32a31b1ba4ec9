"""
Shared pytest fixtures.

ROS isolation: every test that touches DDS gets its own rclpy ``Context`` *and* its own
``ROS_DOMAIN_ID``, so tests, two test runs on one machine, and a robot or a demo running
beside them cannot hear each other.

Domain ids (:func:`next_domain_id`) come from a small per-session pool of ids that are free
on this host when first taken:

* each id is locked for the whole session with ``fcntl.flock`` on
  ``/tmp/sea_adrc_ros_domains/<id>.lock`` (released by the kernel when the process ends,
  even on a crash), so concurrent pytest runs (and ``make demo``) never share a domain; the
  machinery is ``sea_adrc_ros/ros/domain.py``. Its companion
  ``id + 1`` is locked with it (``benchmarks/bench_latency.py`` runs its second process on
  ``BENCH_DOMAIN + 1``), so 232 is never handed out;
* an id is only taken if no DDS participant of any program is on it
  (:func:`sea_adrc_ros.ros.domain.domain_in_use`: its discovery multicast port, or both ports
  of a participant's unicast pair ``7400 + 250 * domain + {10, 11} + 2 * p``, are bound);
* by default ids are tried from the top of the range, away from the 0..101 that robots
  usually use: first those whose ports lie above the kernel's ephemeral port range (on
  Linux 32768..60999 these are 215..232), then 102..214. Robots' ids are never chosen unless
  asked for.

``SEA_TEST_DOMAIN_BASE=N`` asks for ids ``N, N+1, ...`` instead (still locked and checked).
Any id outside Fast DDS's 0..232 is refused with a clear error, before rclpy is touched
(Fast DDS aborts the whole process at 233, without a pytest summary).

The session also sets ``ROS_DOMAIN_ID`` to a locked id of its own (so a stray
``rclpy.init()`` or a subprocess started without ``ros_env`` is on no robot's domain 0) and,
unless set, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (no discovery beyond this host).
"""
from dataclasses import dataclass
import gc
import itertools
import os
import subprocess
import sys
import time
from typing import List

import pytest
from sea_adrc_ros.ros.domain import (  # noqa: F401 (re-exported for tests/test_domain_ids.py)
    _lock_fds, _try_lock, acquire_domain_id, bound_udp_ports, candidate_ids, check_domain_id,
    DOMAIN_GAIN, domain_in_use, domain_ports, DomainIdError, ephemeral_port_range, LOCK_DIR,
    MAX_DOMAIN_ID, PORT_BASE, ROBOT_IDS)

POOL_MAX = 2 * 6       # the pool grows past POOL_SIZE only this far
POOL_WAIT_S = 20.0    # [s] longest wait for a pool id to be left by its last participant
POOL_SIZE = 6         # ids per session; tests cycle through them (a lingering subprocess of
#                       one test never shares the next few tests' domain)

_pool = []       # ids locked by this session, in order of acquisition
_counter = itertools.count()


def parse_domain_base(value):
    """
    Validate ``SEA_TEST_DOMAIN_BASE``.

    Parameters
    ----------
    value : str or None
        The variable's value (None or empty: not set).

    Returns
    -------
    int or None
        The base id in 0..232, or None.

    Raises
    ------
    DomainIdError
        If the value is not an integer in 0..232.

    """
    if value is None or not value.strip():
        return None
    try:
        base = int(value)
    except ValueError:
        raise DomainIdError(f'SEA_TEST_DOMAIN_BASE={value!r} is not an integer') from None
    if not 0 <= base <= MAX_DOMAIN_ID:
        raise DomainIdError(
            f'SEA_TEST_DOMAIN_BASE={base} is outside the ROS domain ids 0..{MAX_DOMAIN_ID} '
            'that Fast DDS supports (it aborts the process above that)')
    return base


def release_domain_id(domain_id):
    """Unlock a domain id taken with :func:`acquire_domain_id` (not one of the pool's)."""
    if domain_id in _pool:
        raise ValueError(f'domain {domain_id} belongs to the session pool')
    os.close(_lock_fds.pop(domain_id))
    os.close(_lock_fds.pop(domain_id + 1))


def next_domain_id():
    """
    Return the domain id for the next test: a free id of the session's pool, in turn.

    The pool grows (one free, locked id at a time) up to :data:`POOL_SIZE`, then ids are
    reused in turn -- but only an id on which no participant is left (its Fast DDS ports are
    all closed). A node an earlier test leaked, or a subprocess still exiting, keeps its
    domain out of use, and the pool grows instead, so it is never heard by a later test.
    """
    k = next(_counter)
    ports = bound_udp_ports()
    if len(_pool) >= POOL_SIZE:
        for i in range(len(_pool)):
            candidate = _pool[(k + i) % len(_pool)]
            if not domain_in_use(candidate, ports):
                return candidate
    if len(_pool) < POOL_MAX:
        try:
            _pool.append(acquire_domain_id(_BASE, ports))
            return _pool[-1]
        except DomainIdError:
            if not _pool:
                raise
    # every id of the pool has a participant and no free id is left on the machine (many
    # test sessions at once): wait for a pool id to be left by its last participant (a
    # subprocess exiting) rather than share it; a domain is never shared silently
    deadline = time.monotonic() + POOL_WAIT_S
    while time.monotonic() < deadline:
        time.sleep(0.1)
        ports = bound_udp_ports()
        for candidate in _pool:
            if not domain_in_use(candidate, ports):
                return candidate
    raise DomainIdError(
        f'tests/conftest.py: every ROS domain of this session ({_pool}) still has a DDS '
        f'participant after {POOL_WAIT_S:.0f} s and no free id is left: a test leaked nodes '
        f'or subprocesses')


_BASE = None    # validated SEA_TEST_DOMAIN_BASE (pytest_configure)


def pytest_make_parametrize_id(config, val, argname):
    """
    Drop the backslashes of regex patterns from generated test ids.

    pytest writes a backslash in an id as two and cannot select such an id again by node id,
    which mutmut does for each mutant's tests (its run stops with
    BadTestExecutionCommandsException).
    """
    if isinstance(val, str) and '\\' in val:
        return val.replace('\\', '')
    return None


def pytest_configure(config):
    """Validate ``SEA_TEST_DOMAIN_BASE``; stray ROS use gets a locked domain, localhost only."""
    global _BASE
    try:
        _BASE = parse_domain_base(os.environ.get('SEA_TEST_DOMAIN_BASE'))
        # Anything that creates a context or a subprocess without the fixtures (a default
        # rclpy.init(), a CLI run with os.environ) lands on this session's own domain, not
        # on a robot's domain 0 nor on a test's.
        os.environ['ROS_DOMAIN_ID'] = str(acquire_domain_id(_BASE))
        # and DDS discovery stays on this host: a robot elsewhere on the network that
        # happens to use one of these ids is never heard (an explicit choice is kept)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    except DomainIdError as exc:
        raise pytest.UsageError(f'tests/conftest.py: {exc}') from None


@pytest.fixture
def domain_id():
    """Provide a fresh ROS_DOMAIN_ID for this test (also for subprocesses it starts)."""
    return next_domain_id()


def _own_participant(domain_id):
    """Whether this process still has a DDS participant on ``domain_id`` (its own sockets)."""
    return domain_in_use(domain_id, bound_udp_ports() - bound_udp_ports(exclude_own=True))


def _destroy_leftover_nodes(context):
    """Destroy, with a warning, the nodes a test left alive on ``context`` (slow: rare)."""
    import warnings

    import rclpy.node
    left = []
    for obj in gc.get_objects():
        if isinstance(obj, rclpy.node.Node) and obj.context is context:
            try:
                name = obj.get_name()
            except Exception:   # noqa: BLE001 (destroyed already: nothing to do)
                continue
            left.append(name)
            obj.destroy_node()
            machine = getattr(obj, '_state_machine', None)   # rclpy 7.1 keeps a lifecycle
            if machine is not None:                          # node's machine, so its node
                machine.destroy_when_not_in_use()
    gc.collect()
    if left:
        warnings.warn(f'a test left node(s) {left} alive: destroyed by the ros_context fixture '
                      '(destroy your nodes; their participant would keep the domain busy)')


@pytest.fixture
def ros_context(domain_id):
    """Yield an initialised private rclpy Context on this test's domain; shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=check_domain_id(domain_id))
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)
        # The DDS participant goes only with the context's last node: a node the test did not
        # destroy keeps its latched (transient local) data alive on this domain, and the
        # pool would avoid the domain for the rest of the session (and run out of ids). A
        # node's GcControl froze the heap and disabled the collector (its destroy_node
        # gives them back): a node left alive would keep it so for the whole session.
        from sea_adrc_ros.nodes.realtime import GcControl
        GcControl.release_all()
        gc.collect()
        if _own_participant(domain_id):
            _destroy_leftover_nodes(context)


@pytest.fixture
def controller_rig(ros_context):
    """Return a factory of ``node_helpers.ControllerRig`` s on the test's context; closes them."""
    from node_helpers import closing_factory, ControllerRig
    yield from closing_factory(ros_context, ControllerRig)


@pytest.fixture
def ros_env(domain_id):
    """Environment for a ROS subprocess on this test's domain (unbuffered Python output)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(check_domain_id(domain_id))
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return env


@dataclass
class ForeignGraph:
    """Another program's ROS graph on this machine: a setpoint source and a plant."""

    domain_id: int
    processes: List[subprocess.Popen]

    def alive(self) -> bool:
        """Return whether every process of the graph still runs."""
        return all(p.poll() is None for p in self.processes)


def _die_with_parent():
    """
    In the child before exec: SIGTERM when the session's process dies, however it ends.

    A session killed without its teardown (a mutmut worker stopped at its first failing test,
    a timeout's SIGKILL) would otherwise leave the graph running for good (Linux prctl).
    """
    import ctypes
    import signal
    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)    # PR_SET_PDEATHSIG = 1


@pytest.fixture(scope='session', autouse=True)
def foreign_graph():
    """
    Run a foreign ROS graph beside the whole suite (issue 8 item 6).

    A latched setpoint of 0.7 and a real-time plant on the package's topic names, on a domain
    of their own, for as long as the session lasts: every test must give the same results
    beside it (``tests/test_isolation.py`` checks that it ran and that a run on its domain
    fails loudly). ``SEA_TEST_FOREIGN_GRAPH=0`` leaves it out.
    """
    if os.environ.get('SEA_TEST_FOREIGN_GRAPH', '1') == '0':
        yield None
        return
    domain = acquire_domain_id(_BASE)      # locked: no test run shares it by accident
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    bin_dir = os.path.dirname(sys.executable)
    commands = [
        [f'{bin_dir}/setpoint_node', '--ros-args', '-p', 'profile:=0.7', '-p', 'rate:=10.0'],
        [f'{bin_dir}/plant_node', '--ros-args', '-p', 'timing:=realtime', '-p', 'rate:=50.0',
         '-p', 'publish_truth:=false'],
    ]
    processes = [subprocess.Popen(c, env=env, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, preexec_fn=_die_with_parent)
                 for c in commands]
    try:
        yield ForeignGraph(domain, processes)
    finally:
        for p in processes:
            p.terminate()
        for p in processes:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Print the random order's seed (pytest-randomly) and the domains used, even with -q."""
    seed = getattr(config.option, 'randomly_seed', None)
    if isinstance(seed, int):
        terminalreporter.write_line(
            f'test order: pytest-randomly seed {seed} (repeat it: --randomly-seed={seed})')
    if _pool:
        terminalreporter.write_line(f'ROS domain ids of this run: {_pool} '
                                    f"(stray use: {os.environ.get('ROS_DOMAIN_ID')})")
