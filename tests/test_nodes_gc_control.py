"""
``gc_control`` (nodes/realtime.py: GcControl): the collector is held off, then given back.

The collector is out of the hot callbacks while a node runs; the heap and the collector are
given back when the last node of the process stops.

A frozen heap is never collected: a node destroyed while the heap stayed frozen (or a second
node's stop re-enabling the collector under the first) once kept every test's controller,
and its DDS participant, alive for the whole session.
"""
import gc
import weakref

import pytest
from sea_adrc_ros.nodes.realtime import GcControl


@pytest.fixture(autouse=True)
def collector_given_back():
    """Start each test with automatic collection (a node an earlier test left may hold it)."""
    GcControl.release_all()
    yield
    GcControl.release_all()


class _Cycle:
    def __init__(self):
        self.me = self


def test_two_users_share_the_collector_and_the_last_stop_gives_it_back():
    assert gc.isenabled()
    first, second = GcControl(True), GcControl(True)
    try:
        first.start()
        assert not gc.isenabled() and gc.get_freeze_count() > 0
        second.start()
        first.stop()
        assert not gc.isenabled()           # the second node still runs
        second.stop()
        assert gc.isenabled() and gc.get_freeze_count() == 0
    finally:
        GcControl.release_all()


def test_an_object_frozen_at_start_is_collected_after_stop():
    control = GcControl(True)
    cycle = _Cycle()
    alive = weakref.ref(cycle)
    control.start()                          # the cycle is frozen now
    del cycle
    gc.collect()
    assert alive() is not None               # frozen: not collected while the node runs
    control.stop()
    gc.collect()
    assert alive() is None


def test_disabled_gc_control_touches_nothing_and_stop_twice_is_harmless():
    control = GcControl(False)
    control.start()
    assert gc.isenabled() and gc.get_freeze_count() == 0
    control.stop()
    enabled = GcControl(True)
    enabled.start()
    enabled.stop()
    enabled.stop()
    assert gc.isenabled() and GcControl._users == 0
