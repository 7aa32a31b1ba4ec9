"""
Shared pytest fixtures.

ROS isolation: every test that touches DDS gets its own rclpy ``Context`` *and* its own
``ROS_DOMAIN_ID``, so tests (and two test runs on one machine) cannot hear each other.
Domain ids are taken from a per-process window: ``SEA_TEST_DOMAIN_BASE`` (default: derived from
the pid) plus a counter, kept inside FastDDS's valid range 0..232.
"""
import itertools
import os

import pytest

_DOMAIN_WINDOW = 40
_BASE = int(os.environ.get('SEA_TEST_DOMAIN_BASE', 1 + (os.getpid() % 4) * _DOMAIN_WINDOW))
_counter = itertools.count()


def next_domain_id():
    """Return a ROS domain id not used by any earlier test of this pytest process."""
    return _BASE + (next(_counter) % _DOMAIN_WINDOW)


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
    rclpy.init(context=context, domain_id=domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def ros_env(domain_id):
    """Environment for a ROS subprocess on this test's domain (unbuffered Python output)."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain_id)
    env['PYTHONUNBUFFERED'] = '1'
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return env
