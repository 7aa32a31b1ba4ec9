"""
Shared pytest fixtures.

ROS isolation: every test that touches DDS gets its own rclpy ``Context`` *and* its own
``ROS_DOMAIN_ID``, so tests, two test runs on one machine, and a robot or a demo running
beside them cannot hear each other.

Domain ids (:func:`next_domain_id`) come from a small per-session pool of ids that are free
on this host when first taken:

* each id is locked for the whole session with ``fcntl.flock`` on
  ``/tmp/sea_adrc_ros_test_domains/<id>.lock`` (released by the kernel when the process
  ends, even on a crash), so concurrent pytest runs never share a domain. Its companion
  ``id + 1`` is locked with it (``benchmarks/bench_latency.py`` runs its second process on
  ``BENCH_DOMAIN + 1``), so 232 is never handed out;
* an id is only taken if no DDS participant of any other program is on it: Fast DDS binds
  the well-known UDP ports ``7400 + 250 * domain + {0, 1}`` (multicast) and
  ``7400 + 250 * domain + {10, 11} + 2 * participant`` (unicast), so an id with any bound UDP
  port in ``[7400 + 250 * domain, 7400 + 250 * domain + 250)`` is skipped;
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
import errno
import fcntl
import gc
import itertools
import os

import pytest

MAX_DOMAIN_ID = 232   # Fast DDS: 7400 + 250 * 233 + offsets does not fit a 16-bit UDP port
POOL_SIZE = 6         # ids per session; tests cycle through them (a lingering subprocess of
#                       one test never shares the next few tests' domain)
LOCK_DIR = '/tmp/sea_adrc_ros_test_domains'
ROBOT_IDS = range(0, 102)   # ROS 2's "safe" range, where robots and demos usually live
PORT_BASE, DOMAIN_GAIN = 7400, 250   # Fast DDS PortParameters defaults (portBase, domainIDGain)

_pool = []       # ids locked by this session, in order of acquisition
_lock_fds = {}   # domain id -> open, flock'ed file descriptor (kept for the session)
_counter = itertools.count()


class DomainIdError(RuntimeError):
    """No valid, free ROS domain id could be chosen for the tests."""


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


def check_domain_id(domain_id):
    """Return ``domain_id`` as an int if it is a valid Fast DDS domain id, else raise."""
    if isinstance(domain_id, bool) or not isinstance(domain_id, int) \
            or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise DomainIdError(
            f'ROS domain id {domain_id!r} is outside 0..{MAX_DOMAIN_ID} (Fast DDS)')
    return domain_id


def domain_ports(domain_id):
    """UDP ports [first, last) that Fast DDS derives from ``domain_id`` (well-known ports)."""
    first = PORT_BASE + DOMAIN_GAIN * check_domain_id(domain_id)
    return first, min(first + DOMAIN_GAIN, 65536)


def bound_udp_ports():
    """Set of local UDP ports bound by any process in this network namespace (Linux)."""
    ports = set()
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            with open(table) as stream:
                next(stream)
                for line in stream:
                    ports.add(int(line.split()[1].rsplit(':', 1)[1], 16))
        except OSError:   # no IPv6, or not Linux: then only the locks protect
            continue
    return ports


def ephemeral_port_range():
    """Kernel ephemeral port range (first, last), default Linux's 32768..60999."""
    try:
        with open('/proc/sys/net/ipv4/ip_local_port_range') as stream:
            first, last = (int(v) for v in stream.read().split())
            return first, last
    except (OSError, ValueError):
        return 32768, 60999


def candidate_ids(base=None):
    """
    Domain ids to try, in order of preference.

    Parameters
    ----------
    base : int or None
        ``SEA_TEST_DOMAIN_BASE``: then ``base, base+1, ..., 232``.

    """
    if base is not None:
        return list(range(check_domain_id(base), MAX_DOMAIN_ID + 1))
    lo, hi = ephemeral_port_range()
    ids = [d for d in range(MAX_DOMAIN_ID, -1, -1) if d not in ROBOT_IDS]
    clear = [d for d in ids if domain_ports(d)[0] > hi or domain_ports(d)[1] <= lo]
    return clear + [d for d in ids if d not in clear]


def domain_in_use(domain_id, bound_ports):
    """Whether any of ``bound_ports`` is one of ``domain_id``'s Fast DDS ports."""
    first, last = domain_ports(domain_id)
    return any(first <= p < last for p in bound_ports)


def _try_lock(domain_id):
    """Lock ``domain_id`` for this process; return the fd, or None if another run holds it."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    try:
        os.chmod(LOCK_DIR, 0o1777)   # other users' runs lock here too
    except OSError:
        pass
    path = os.path.join(LOCK_DIR, f'{domain_id}.lock')
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except PermissionError:   # another user's lock file: a read-only fd locks it as well
        fd = os.open(path, os.O_RDONLY)
    try:
        os.fchmod(fd, 0o666)   # despite the umask
    except OSError:
        pass   # another user's file: locking it still works
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            return None
        raise
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f'{os.getpid()}\n'.encode())   # who holds it, for a curious human
    except OSError:
        pass
    return fd


def acquire_domain_id(base=None, bound_ports=None):
    """
    Lock and return a domain id that no other test run holds and no DDS participant uses.

    Parameters
    ----------
    base : int or None
        Validated ``SEA_TEST_DOMAIN_BASE`` (see :func:`candidate_ids`).
    bound_ports : set of int, optional
        Bound UDP ports (default: :func:`bound_udp_ports` now).

    Raises
    ------
    DomainIdError
        If every candidate is locked or in use.

    """
    ports = bound_udp_ports() if bound_ports is None else bound_ports
    for domain_id in candidate_ids(base):
        companion = domain_id + 1   # reserved too: programs the tests start may use id + 1
        if companion > MAX_DOMAIN_ID or {domain_id, companion} & set(_lock_fds):
            continue
        if domain_in_use(domain_id, ports) or domain_in_use(companion, ports):
            continue   # a participant (a robot, a demo, a run without our locks) is there
        fd = _try_lock(domain_id)
        if fd is None:
            continue
        fd_companion = _try_lock(companion)
        if fd_companion is None:
            os.close(fd)
            continue
        _lock_fds[domain_id] = fd
        _lock_fds[companion] = fd_companion
        return domain_id
    where = f'{base}..{MAX_DOMAIN_ID}' if base is not None else \
        f'{ROBOT_IDS.stop}..{MAX_DOMAIN_ID}'
    raise DomainIdError(f'no free ROS domain id in {where}: all are locked by other test runs '
                        f'(in {LOCK_DIR}) or have DDS participants on them')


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
    try:
        _pool.append(acquire_domain_id(_BASE, ports))
        return _pool[-1]
    except DomainIdError:
        if not _pool:
            raise
        return _pool[k % len(_pool)]   # every id busy and none left: the old behaviour


_BASE = None    # validated SEA_TEST_DOMAIN_BASE (pytest_configure)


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
        # The DDS participant goes only when the Context is collected: until then a node the
        # test did not destroy keeps its latched (transient local) data alive on this domain,
        # and the pool reuses domains, so a later test would hear it.
        gc.collect()


@pytest.fixture
def ros_env(domain_id):
    """Environment for a ROS subprocess on this test's domain (unbuffered Python output)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(check_domain_id(domain_id))
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return env


def pytest_terminal_summary(terminalreporter, exitstatus, config):
    """Print the random order's seed (pytest-randomly) and the domains used, even with -q."""
    seed = getattr(config.option, 'randomly_seed', None)
    if isinstance(seed, int):
        terminalreporter.write_line(
            f'test order: pytest-randomly seed {seed} (repeat it: --randomly-seed={seed})')
    if _pool:
        terminalreporter.write_line(f'ROS domain ids of this run: {_pool} '
                                    f"(stray use: {os.environ.get('ROS_DOMAIN_ID')})")
