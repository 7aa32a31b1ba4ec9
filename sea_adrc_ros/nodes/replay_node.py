"""
Replay node: publish a recorded MCAP bag back onto its topics with the original timing.

Python API
----------
::

    from sea_adrc_ros.nodes.replay_node import ReplayNode, make_replay

    node = make_replay(context, 'run.mcap', rate=2.0, topics=['/setpoint'],
                       remap={'/setpoint': '/replayed/setpoint'}, publish_clock=True)
    executor.add_node(node)
    node.play(executor)      # blocking; spins the executor while waiting between messages
    node.stats()             # {'published': n, 'loops': 1, 'max_late_ms': ..., ...}

Call :meth:`ReplayNode.play` from the thread that owns the executor, not from a callback.

Parameters: ``bag`` (``.mcap`` file or bag folder), ``rate`` (speed factor > 0),
``topics`` (string[]; empty = all), ``remap`` (string[] of ``old:=new``), ``start_offset``
[s] from the bag start, ``loop`` (bool), ``publish_clock`` (bool: publish ``/clock`` with
each message's log time; a recorded ``/clock`` is then not replayed), ``qos_depth``
[messages], ``wait_for_subscribers`` [s] (wait up to this long for a subscriber on every
played topic before starting).

Timing: message k is due at ``t0 + (log_time_k - origin) / rate`` on the steady clock
(:class:`~sea_adrc_ros.bag.schedule.ReplaySchedule`, absolute deadlines, so errors do not
accumulate); :class:`~sea_adrc_ros.bag.schedule.Pacer` waits for each deadline on the clock it
is given (``time.monotonic_ns`` here, a fake clock in the tests): it spins the executor until
an adaptive margin (0.5-5 ms) before the deadline, then busy-waits, still spinning with a zero
timeout. ``play(before_publish=...)`` lets a caller hold each message back, e.g. in lockstep
until a consumer answered the previous sample. Messages are published as the recorded
CDR bytes (``Publisher.publish(bytes)`` -> ``publish_raw``), with the QoS recorded in the
bag's ``offered_qos_profiles`` (rosbag2's rule: the common profile if all publishers agreed,
else reliable/volatile; keep-last ``qos_depth``).
"""
import argparse
import sys
import time

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.bag.qos_yaml import adapt_offer_to_recorded, profile_to_rclpy
from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.bag.schedule import Pacer, parse_remaps, play_passes, ReplaySchedule
from sea_adrc_ros.core.errors import (add_version_argument, help_line, InputError, settings_epilog,
                                      without_ros_arguments)
from sea_adrc_ros.core.settings import REPLAY_SETTINGS
from sea_adrc_ros.nodes.parameters import declare_settings, guard_parameters
from sea_adrc_ros.nodes.process import run_main, spin_until
from sea_adrc_ros.ros.contract import message_class
from sea_adrc_ros.ros.qos import CLOCK_QOS   # as rclpy's TimeSource subscribes to /clock

__all__ = ['CLOCK_QOS', 'ReplayNode', 'build_parser', 'main', 'make_replay', 'play_main']

DEFAULT_QOS_DEPTH = 100  # [messages] keep-last depth of the replay publishers
_LEAD_IN_NS = 20_000_000     # [ns] between play() start and the first message
_CATCH_UP_SPINS = 4  # callbacks served after each late publication
_ACK_TIMEOUT_S = 5.0  # [s] longest wait for reliable subscribers' acks before exiting


class ReplayNode(Node):
    """
    Publish a bag's messages with their recorded timing.

    Parameters
    ----------
    node_name : str
        Node name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``parameter_overrides``, ...).

    """

    def __init__(self, node_name='replay', **kwargs):
        super().__init__(node_name, **kwargs)
        try:
            self._start()
        except BaseException:   # a bad bag or setting: no half-built node is left behind
            Node.destroy_node(self)
            raise

    def _start(self):
        # every parameter from the one table (core.settings), checked there
        declare_settings(self, REPLAY_SETTINGS, defaults={'qos_depth': DEFAULT_QOS_DEPTH})
        guard_parameters(self)   # no parameter can be unset
        bag = self.get_parameter('bag').value
        if not bag:
            raise InputError("parameter 'bag' is required (--ros-args -p bag:=RUN.mcap)")
        self.rate = float(self.get_parameter('rate').value)
        self._schedule_check = ReplaySchedule(0, self.rate)  # validates rate
        offset = float(self.get_parameter('start_offset').value)
        self.loop = bool(self.get_parameter('loop').value)
        self.publish_clock = bool(self.get_parameter('publish_clock').value)
        depth = int(self.get_parameter('qos_depth').value)
        self._wait_subs = float(self.get_parameter('wait_for_subscribers').value)
        remaps = parse_remaps([r for r in self.get_parameter('remap').value if r])

        self.reader = BagReader(bag)
        selected = [t for t in self.get_parameter('topics').value if t]
        selected = [t if t.startswith('/') else '/' + t for t in selected]
        unknown = sorted(set(selected) - set(self.reader.topics))
        if unknown:
            raise ValueError(f'topics not in {bag}: {unknown} '
                             f'(recorded: {sorted(self.reader.topics)})')
        names = selected or sorted(self.reader.topics)
        if self.publish_clock:
            names = [t for t in names if t != '/clock']
        self.origin_ns = self.reader.start_ns + round(offset * 1e9)
        self._replay_pubs = {}  # recorded topic -> publisher
        for topic in names:
            info = self.reader.topics[topic]
            cls = self._message_class(bag, info, required=bool(selected))
            if cls is None:
                continue
            qos = profile_to_rclpy(adapt_offer_to_recorded(info.offered_qos_profiles, depth))
            self._replay_pubs[topic] = self.create_publisher(cls, remaps.get(topic, topic), qos)
        self._clock_pub = self.create_publisher(Clock, '/clock', CLOCK_QOS) \
            if self.publish_clock else None
        self._reset_stats()
        self.get_logger().info(
            f'replaying {bag}: {names} at rate {self.rate}'
            + (f', remapped {remaps}' if remaps else '') + (', loop' if self.loop else ''))

    def _message_class(self, bag, info, required):
        """Return the ROS class of a recorded topic; None (skipped) if it cannot be played."""
        problem = None
        if info.message_encoding != 'cdr':
            problem = f'holds {info.message_encoding or "unencoded"} messages, not ROS 2 CDR'
        else:
            try:
                return message_class(info.msg_type)
            except (ImportError, AttributeError, ValueError) as error:
                problem = f'has type {info.msg_type!r}, not an installed ROS message ({error})'
        if required:
            raise InputError(f'{bag}: topic {info.name} {problem}')
        self.get_logger().warning(f'{bag}: not replaying {info.name}: it {problem}')
        return None

    @property
    def topic_names(self):
        """Map recorded topic -> published (remapped) topic name."""
        return {t: p.topic_name for t, p in self._replay_pubs.items()}

    def stop(self):
        """Ask :meth:`play` to return after the current message."""
        self._stop = True

    def wait_for_subscribers(self, executor=None, timeout_sec=None):
        """Wait until every replay publisher has a subscriber; return True if they all do."""
        timeout = self._wait_subs if timeout_sec is None else timeout_sec
        spin_until(executor, lambda: self._stop or all(
            p.get_subscription_count() > 0 for p in self._replay_pubs.values()),
            timeout=timeout, period=0.01)
        return all(p.get_subscription_count() > 0 for p in self._replay_pubs.values())

    def _reset_stats(self):
        self._stop = False
        self._counts = dict.fromkeys(self._replay_pubs, 0)
        self._clock_count = 0
        self._loops = 0
        self._max_late_ns = 0

    def _running(self):
        return not self._stop and self.context.ok()

    @staticmethod
    def _settle(executor, budget_s=0.05):
        """Run the executor's already-pending work (graph, discovery) before timing starts."""
        deadline = time.monotonic() + budget_s
        while time.monotonic() < deadline:
            before = time.monotonic()
            executor.spin_once(timeout_sec=0.0)
            if time.monotonic() - before < 1e-4:
                break

    @staticmethod
    def steady_pacer(executor=None):
        """
        Return the :class:`~sea_adrc_ros.bag.schedule.Pacer` that :meth:`play` uses by default.

        It waits on ``time.monotonic_ns``; with an executor it spins it while waiting (also
        during the busy-wait margin, so nodes in it keep working), else it sleeps.
        """
        if executor is None:
            return Pacer(time.monotonic_ns, time.sleep)
        return Pacer(time.monotonic_ns, lambda s: executor.spin_once(timeout_sec=s),
                     poll=lambda: executor.spin_once(timeout_sec=0.0))

    def play(self, executor=None, loops=None, pacer=None, before_publish=None):
        """
        Play the bag (blocking).

        Parameters
        ----------
        executor : rclpy executor or None
            Spun while waiting between messages (the executor this node and its peers are in).
        loops : int or None
            Number of passes; default 1, or unlimited with the ``loop`` parameter.
        pacer : sea_adrc_ros.bag.schedule.Pacer, optional
            Clock and waiting (default :meth:`steady_pacer`); a test passes a fake clock.
        before_publish : callable (str, int) -> None, optional
            Called as ``before_publish(topic, log_ns)`` just before each bag message is
            published (after its deadline), e.g. to wait in lockstep until a consumer has
            answered the previous sample; the time it takes makes later messages late.

        Returns
        -------
        dict
            :meth:`stats`.

        """
        self._reset_stats()   # each play() is a fresh run with its own statistics
        if self._wait_subs > 0:
            self.wait_for_subscribers(executor)
        passes = loops if loops is not None else (None if self.loop else 1)
        topics = list(self._replay_pubs)
        if self._clock_pub is not None and not topics:
            topics = None
        if executor is not None:
            self._settle(executor)
        pacer = self.steady_pacer(executor) if pacer is None else pacer
        # a short lead-in absorbs the first publications' set-up cost
        schedule = ReplaySchedule(self.origin_ns, self.rate, lead_in_ns=_LEAD_IN_NS)
        last_clock = [None]   # log time [ns] of the last /clock published in this pass

        def open_pass():
            last_clock[0] = None
            return ((m.log_time, m) for m in self.reader.messages(
                topics=topics, start_ns=self.origin_ns))

        def publish(msg, log_ns, late_ns):
            self._max_late_ns = max(self._max_late_ns, late_ns)
            if self._clock_pub is not None and log_ns != last_clock[0]:
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(log_ns, 1_000_000_000)
                self._clock_pub.publish(clock)
                self._clock_count += 1
                last_clock[0] = log_ns
            pub = self._replay_pubs.get(msg.topic)
            if pub is not None:
                if before_publish is not None:
                    before_publish(msg.topic, log_ns)
                pub.publish(msg.data)
                self._counts[msg.topic] += 1
            if executor is not None and late_ns > 0:
                # behind schedule (a stall): let same-executor consumers take what was
                # just sent (and answer it) before the catch-up burst overflows their
                # keep-last queues; spin_once(0) returns at once when nothing is pending
                for _ in range(_CATCH_UP_SPINS):
                    executor.spin_once(timeout_sec=0.0)

        self._loops = play_passes(open_pass, schedule, pacer, publish, passes=passes,
                                  running=self._running)
        return self.stats()

    def wait_for_acks(self, timeout_sec=_ACK_TIMEOUT_S):
        """
        Block until every reliable subscriber acknowledged all replayed messages.

        Call it before destroying the node (``play_main`` does): a reliable message not yet
        acknowledged when its publisher goes away is lost, e.g. the last ones of a short
        replay whose subscriber's process is busy.

        Parameters
        ----------
        timeout_sec : float
            Give up after this long [s].

        Returns
        -------
        bool
            True if everything was acknowledged.

        """
        deadline = time.monotonic() + timeout_sec
        for pub in self._replay_pubs.values():   # best-effort ones return True at once
            left = max(0.0, deadline - time.monotonic())
            if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                return False
        return True

    def stats(self):
        """Messages published per topic, /clock messages, passes, worst lateness [ms]."""
        return {'published': sum(self._counts.values()), 'topics': dict(self._counts),
                'clock': self._clock_count, 'loops': self._loops,
                'max_late_ms': self._max_late_ns / 1e6}


def make_replay(context, bag, rate=1.0, topics=None, remap=None, start_offset=0.0, loop=False,
                publish_clock=False, **params):
    """
    Create a :class:`ReplayNode` in an existing context.

    Parameters
    ----------
    context : rclpy.context.Context
        Initialised context.
    bag : str
        ``.mcap`` file or bag folder.
    rate : float > 0
        Speed factor.
    topics : list of str or None
        Recorded topics to play (all if None).
    remap : dict or list of str or None
        ``{'/old': '/new'}`` or ``['/old:=/new']``.
    start_offset : float
        Skip this much of the bag [s].
    loop : bool
        Repeat forever (``play(loops=n)`` bounds it).
    publish_clock : bool
        Publish ``/clock`` from the log times.
    **params
        ``qos_depth``, ``wait_for_subscribers``.

    """
    if isinstance(remap, dict):
        remap = [f'{k}:={v}' for k, v in remap.items()]
    overrides = [Parameter('bag', value=str(bag)), Parameter('rate', value=float(rate)),
                 Parameter('topics', value=list(topics or ['']) or ['']),
                 Parameter('remap', value=list(remap or ['']) or ['']),
                 Parameter('start_offset', value=float(start_offset)),
                 Parameter('loop', value=bool(loop)),
                 Parameter('publish_clock', value=bool(publish_clock))]
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return ReplayNode(context=context, parameter_overrides=overrides)


def play_main(args=None, parameter_overrides=None, report=None) -> int:
    """
    Init, play the bag once (or looping) in a single-threaded executor, clean up.

    The body of ``replay_node`` and ``sea_replay``. SIGINT/SIGTERM stop the replay; a bad
    parameter (e.g. a missing bag) is reported on stderr with exit code 1.

    Parameters
    ----------
    args : list of str, optional
        Command line for ``rclpy.init`` (``--ros-args ...``).
    parameter_overrides : list of Parameter, optional
        Node parameters (``bag``, ``rate``, ...).
    report : callable, optional
        Called with the replay statistics (default: the node's logger).

    """
    def play(node, executor):
        stats = node.play(executor)
        if not node.wait_for_acks():
            node.get_logger().warning(
                f'not every replayed message was acknowledged within {_ACK_TIMEOUT_S} s')
        (report or (lambda s: node.get_logger().info(f'replay done: {s}')))(stats)

    return run_main(lambda: ReplayNode(parameter_overrides=parameter_overrides or []), args,
                    executor_kind='single_threaded', body=play)


def build_parser():
    """Return the ``--help``/``--version`` parser of ``replay_node`` (ROS args aside)."""
    parser = argparse.ArgumentParser(
        prog='replay_node', description=help_line(__doc__),
        epilog=settings_epilog(REPLAY_SETTINGS),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version_argument(parser)
    return parser


def main(args=None):
    """
    Play the bag given by the ``bag`` parameter; SIGINT/SIGTERM stop it.

    ``--help`` and ``--version`` are answered before anything is created.
    """
    argv = list(sys.argv if args is None else args)
    build_parser().parse_args(without_ros_arguments(argv[1:]))
    return play_main(args)


if __name__ == '__main__':
    raise SystemExit(main())
