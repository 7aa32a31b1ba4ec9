"""
The tests' ROS domain ids (tests/conftest.py): validated, locked per session, chosen free.

Real processes, real locks and a real DDS participant; nothing is mocked.
"""
import os
import subprocess
import sys
import textwrap

import conftest
from conftest import (acquire_domain_id, bound_udp_ports, candidate_ids, check_domain_id,
                      domain_in_use, domain_ports, DomainIdError, MAX_DOMAIN_ID,
                      parse_domain_base, POOL_SIZE, release_domain_id)
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))

# a separate test session: takes POOL_SIZE ids, prints them, holds them until stdin closes
CHILD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {here!r})
    import conftest
    ids = [conftest.acquire_domain_id() for _ in range(conftest.POOL_SIZE)]
    print(' '.join(map(str, ids)), flush=True)
    sys.stdin.read()
""").format(here=HERE)


@pytest.mark.parametrize('value', ['233', '-1', '1000', 'x', '4.5'])
def test_a_bad_domain_base_is_refused_with_the_reason(value):
    with pytest.raises(DomainIdError, match='SEA_TEST_DOMAIN_BASE'):
        parse_domain_base(value)


def test_valid_bases_and_ids():
    assert parse_domain_base(None) is None and parse_domain_base('') is None
    assert parse_domain_base('0') == 0 and parse_domain_base(' 232 ') == 232
    assert check_domain_id(232) == 232
    for bad in (233, -1, True, '7', 7.0):
        with pytest.raises(DomainIdError, match='0..232'):
            check_domain_id(bad)
    assert candidate_ids(230) == [230, 231, 232]


def test_the_default_ids_avoid_robots_and_ephemeral_ports_first():
    ids = candidate_ids()
    assert len(ids) == len(set(ids)) and set(ids) <= set(range(102, MAX_DOMAIN_ID + 1))
    lo, hi = conftest.ephemeral_port_range()
    # ids whose ports the kernel never hands out come first (215..232 on stock Linux)
    clear = [d for d in ids if domain_ports(d)[0] > hi or domain_ports(d)[1] <= lo]
    assert clear and ids[:len(clear)] == clear
    # the last id's unicast ports still fit a UDP port (participant 0: +10 and +11), the
    # next id's do not
    last = conftest.PORT_BASE + conftest.DOMAIN_GAIN * MAX_DOMAIN_ID
    assert last + 11 <= 65535 < last + conftest.DOMAIN_GAIN


def test_this_sessions_ids_are_locked_against_other_sessions(domain_id):
    assert domain_id in conftest._pool and domain_id in conftest._lock_fds
    for held in conftest._pool:
        for locked in (held, held + 1):   # the id and its companion
            assert conftest._try_lock(locked) is None, locked  # a second open file cannot


def test_stray_ros_use_has_a_locked_domain_of_its_own():
    stray = int(os.environ['ROS_DOMAIN_ID'])
    assert stray in conftest._lock_fds and stray not in conftest._pool
    assert os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']


def test_concurrent_sessions_never_share_a_domain():
    children = [subprocess.Popen([sys.executable, '-c', CHILD], stdin=subprocess.PIPE,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                for _ in range(2)]
    try:
        taken = [set(map(int, child.stdout.readline().split())) for child in children]
    finally:
        for child in children:
            child.communicate('', timeout=30)
    assert all(len(ids) == POOL_SIZE for ids in taken), [c.returncode for c in children]
    ours = set(conftest._lock_fds)
    pairs = [ids | {d + 1 for d in ids} for ids in taken]   # ids and their companions
    assert not pairs[0] & pairs[1] and not (pairs[0] | pairs[1]) & ours, (taken, ours)
    assert MAX_DOMAIN_ID not in taken[0] | taken[1]   # 232 + 1 would abort Fast DDS


def test_a_domain_with_a_dds_participant_is_not_chosen():
    """A participant of a run without our lock (a robot, a demo) keeps its domain."""
    import rclpy
    from rclpy.context import Context

    occupied = acquire_domain_id()   # locked by us, outside the pool
    context = Context()
    rclpy.init(context=context, domain_id=occupied)
    node = None
    try:
        node = rclpy.create_node('occupant', context=context)
        ports = bound_udp_ports()
        assert domain_in_use(occupied, ports), 'no Fast DDS port seen for the domain'
        release_domain_id(occupied)   # now only the participant marks it
        try:
            other = acquire_domain_id(occupied)   # tries occupied, occupied + 1, ...
        except DomainIdError:
            other = None                          # (occupied was the last id, 232)
        assert other != occupied
        if other is not None:
            release_domain_id(other)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
        if occupied in conftest._lock_fds:
            release_domain_id(occupied)


def test_a_domain_with_a_leaked_participant_is_not_handed_out_again(ros_context, domain_id):
    """A node left alive by an earlier test keeps its domain away from every later test."""
    import rclpy

    node = rclpy.create_node('leaked', context=ros_context)
    try:
        # more than a whole cycle of the pool: a reuse would hand out domain_id again
        later = [conftest.next_domain_id() for _ in range(2 * POOL_SIZE + 1)]
        assert domain_id not in later
    finally:
        node.destroy_node()
    again = [conftest.next_domain_id() for _ in range(len(conftest._pool))]
    assert domain_id in again   # free again once the participant is gone


def _bind_udp(port):
    import socket
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(('0.0.0.0', port))
    return sock


def test_a_lone_port_in_a_domains_block_is_not_a_participant_but_a_unicast_pair_is():
    """Any program's ephemeral socket may land in a block; only Fast DDS's pattern counts."""
    domain = 150
    first, last = domain_ports(domain)
    assert not domain_in_use(domain, {first + 57})             # an odd, unpaired port
    assert not domain_in_use(domain, {first + 14})             # participant 2's metatraffic only
    assert domain_in_use(domain, {first + 14, first + 15})     # ... and its user traffic
    assert domain_in_use(domain, {first})                      # the discovery multicast port
    assert not domain_in_use(domain, {first + 15, first + 16})   # not a pair (odd, even)
    assert not domain_in_use(domain, {first - 1, last, last + 1})   # other domains' ports
    assert domain_in_use(domain, {last - 2, last - 1})         # the block's last pair


def _domain_with_our_unicast_pair(tries=8):
    """
    Return ``(domain, sockets)``: a free, locked domain with participant 0's pair bound here.

    Below id 215 a domain's ports lie in the kernel's ephemeral range, where any program's
    socket (the other pytest worker's DDS participants among them) may hold one of the two
    ports already: such a domain is passed over (it stays locked) and the next one is taken.
    """
    for _ in range(tries):
        domain = acquire_domain_id()
        first, _ = domain_ports(domain)
        own = []
        try:
            own = [_bind_udp(first + 10), _bind_udp(first + 11)]
            return domain, own
        except OSError:
            for sock in own:
                sock.close()
    raise AssertionError(f'no domain with a free unicast pair in {tries} tries')


def test_foreign_participants_counts_other_processes_only():
    from sea_adrc_ros.ros.domain import foreign_participants
    domain, own = _domain_with_our_unicast_pair()
    first, _ = domain_ports(domain)
    child = None
    try:
        assert domain_in_use(domain, bound_udp_ports()) and not foreign_participants(domain)
        for sock in own:
            sock.close()
        child = subprocess.Popen(
            [sys.executable, '-c', textwrap.dedent(f"""
                import socket, sys
                socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(2)]
                for offset, sock in zip((10, 11), socks):
                    sock.bind(('0.0.0.0', {first} + offset))
                print('bound', flush=True)
                sys.stdin.read()
            """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        assert child.stdout.readline().strip() == 'bound'
        assert foreign_participants(domain)
    finally:
        for sock in own:
            sock.close()
        if child is not None:
            child.communicate('', timeout=30)
        release_domain_id(domain)
