"""
ROS domain ids that no other program uses: probed, validated and locked (no rclpy needed).

Fast DDS derives its UDP ports from the domain id: ``7400 + 250 * domain`` (discovery
multicast, bound by every participant when discovery reaches the subnet) and the unicast pair
``7400 + 250 * domain + 10 + 2 * p`` / ``+ 11 + 2 * p`` that participant ``p`` of the domain
binds (every participant, also with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``). One rule,
:func:`domain_in_use`, says a domain has a participant on this host: its multicast port is
bound, or both ports of one unicast pair are. Any other port in the block is not a
participant: for domains 102..214 the block lies in the kernel's ephemeral range, where any
program's sockets land (DDS participants' own sending sockets among them), and a lone
ephemeral socket on a pair's port is not counted. An id is taken only if it has no
participant AND its lock file (``fcntl.flock`` on ``LOCK_DIR/<id>.lock``, released by the
kernel when the process ends, even on a crash) could be locked, so two programs that use this
module never share a domain. The companion id + 1 is locked with it
(``benchmarks/bench_latency.py`` runs its second process there).

Ids are tried from the top of the range, away from the 0..101 that robots usually use:
first those whose ports lie above the kernel's ephemeral port range (on Linux
32768..60999: 215..232), then 102..214. Used by the tests (``tests/conftest.py``) and by
``make demo`` (:func:`isolate_environment`).
"""
import errno
import fcntl
import os

__all__ = ['MAX_DOMAIN_ID', 'ROBOT_IDS', 'LOCK_DIR', 'DomainIdError', 'check_domain_id',
           'domain_ports', 'bound_udp_ports', 'ephemeral_port_range', 'candidate_ids',
           'domain_in_use', 'foreign_participants', 'acquire_domain_id',
           'isolate_environment']

MAX_DOMAIN_ID = 232   # Fast DDS: 7400 + 250 * 233 + offsets does not fit a 16-bit UDP port
LOCK_DIR = '/tmp/sea_adrc_ros_domains'
ROBOT_IDS = range(0, 102)   # ROS 2's "safe" range, where robots and demos usually live
PORT_BASE, DOMAIN_GAIN = 7400, 250   # Fast DDS PortParameters defaults (portBase, domainIDGain)

_lock_fds = {}   # domain id -> open, flock'ed file descriptor (kept for the process)


class DomainIdError(RuntimeError):
    """No valid, free ROS domain id could be chosen."""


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


def _own_socket_inodes():
    """Inodes of the sockets this process holds open (``/proc/self/fd``), Linux."""
    inodes = set()
    try:
        for fd in os.listdir('/proc/self/fd'):
            try:
                target = os.readlink(f'/proc/self/fd/{fd}')
            except OSError:
                continue
            if target.startswith('socket:['):
                inodes.add(int(target[8:-1]))
    except OSError:
        pass
    return inodes


def bound_udp_ports(exclude_own: bool = False):
    """
    Set of local UDP ports bound by any process in this network namespace (Linux).

    With ``exclude_own``, sockets of this process are left out (by inode), so the result
    is what OTHER programs bind, although DDS participants share their multicast ports.
    """
    own = _own_socket_inodes() if exclude_own else set()
    ports = set()
    for table in ('/proc/net/udp', '/proc/net/udp6'):
        try:
            with open(table) as stream:
                next(stream)
                for line in stream:
                    fields = line.split()
                    if own and len(fields) > 9 and int(fields[9]) in own:
                        continue
                    ports.add(int(fields[1].rsplit(':', 1)[1], 16))
        except OSError:   # no IPv6, or not Linux: then only the locks protect
            continue
    return ports


def foreign_participants(domain_id: int) -> bool:
    """Whether another process on this host has a DDS participant on ``domain_id``."""
    return domain_in_use(domain_id, bound_udp_ports(exclude_own=True))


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
        First id: then ``base, base+1, ..., 232``.

    """
    if base is not None:
        return list(range(check_domain_id(base), MAX_DOMAIN_ID + 1))
    lo, hi = ephemeral_port_range()
    ids = [d for d in range(MAX_DOMAIN_ID, -1, -1) if d not in ROBOT_IDS]
    clear = [d for d in ids if domain_ports(d)[0] > hi or domain_ports(d)[1] <= lo]
    return clear + [d for d in ids if d not in clear]


def domain_in_use(domain_id, bound_ports):
    """
    Whether ``bound_ports`` show a Fast DDS participant on ``domain_id``.

    A participant binds the domain's discovery multicast port (``7400 + 250 * domain``) or,
    as participant ``p``, both ports of the unicast pair ``+ 10 + 2 * p`` and ``+ 11 + 2 * p``.
    """
    first, last = domain_ports(domain_id)
    if first in bound_ports:
        return True
    return any(port in bound_ports and port + 1 in bound_ports
               for port in range(first + 10, last - 1, 2))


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
    Lock and return a domain id that no other run holds and no DDS participant uses.

    Parameters
    ----------
    base : int or None
        First id to try (see :func:`candidate_ids`); None: the default order.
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
    raise DomainIdError(f'no free ROS domain id in {where}: all are locked by other runs '
                        f'(in {LOCK_DIR}) or have DDS participants on them')


def isolate_environment(environ=None, program: str = 'sea_adrc_ros') -> int:
    """
    Put this process (and its children) on a free, locked domain, discovery on this host.

    An explicit ``ROS_DOMAIN_ID`` is kept (the user chose it); otherwise a free id is
    locked (:func:`acquire_domain_id`) and set. ``ROS_AUTOMATIC_DISCOVERY_RANGE`` defaults to
    ``LOCALHOST``, so nothing beyond this host is discovered. Call before ``rclpy.init``.

    Returns
    -------
    int
        The domain id now in ``environ['ROS_DOMAIN_ID']``.

    """
    environ = os.environ if environ is None else environ
    explicit = environ.get('ROS_DOMAIN_ID', '').strip()
    if explicit:
        try:
            domain_id = check_domain_id(int(explicit))
        except ValueError:
            raise DomainIdError(f'ROS_DOMAIN_ID={explicit!r} is not an integer') from None
    else:
        domain_id = acquire_domain_id()
        environ['ROS_DOMAIN_ID'] = str(domain_id)
    environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain_id
