"""
The bag loader reads user bags right (issue 9, item 5; docs/reports.md).

User bags written with the project's own writer (tests/_report_bags.py): a real-time run
stamped on the wall clock (around 1.797e9 s) with a start transient, a bag without
configuration topics, a sim-time bag. The divergence rule is checked on hand-made signals
whose answer is known.
"""
import math

from _report_bags import (FLOAT64, NOT_CDR, offline_run, raw_bag, WALL_ORIGIN_NS,
                          write_user_bag)
import numpy as np
import pytest
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.tools.analysis import (CLOCK, divergence_time, run_metrics, SIM_TIME,
                                         start_transient_end, TIME_ORIGIN, WALL_CLOCK)
from sea_adrc_ros.tools.bag_records import load_recorded_run


@pytest.fixture(scope='module')
def force_run():
    """Run split_eso offline for 0.5 s (force: setpoint step at 0.1 s, load step at 0.3 s)."""
    return offline_run()


@pytest.fixture(scope='module')
def wall_bag(force_run, tmp_path_factory):
    """Record the run as a real-time user bag: wall-clock stamps, 20-sample start transient."""
    scenario, record = force_run
    path = tmp_path_factory.mktemp('user') / 'position_gpio' / 'eladrc.mcap'  # names lie
    return write_user_bag(path, scenario, record, origin_ns=WALL_ORIGIN_NS, transient=20,
                          truth_delay=5, dropped_truth=(200, 377))


def test_the_time_axis_runs_from_the_first_sample(wall_bag, force_run):
    _, record = force_run
    run = load_recorded_run(wall_bag)
    t = run.columns['t']
    assert t[0] == 0.0
    np.testing.assert_allclose(t, record.columns['t'], atol=1e-9)   # 1 ms steps from 0
    assert run.configuration[TIME_ORIGIN] == WALL_ORIGIN_NS
    assert run.configuration[CLOCK] == WALL_CLOCK
    # the plant's events are plant time (from its first sample): they stay on the axis
    assert run.events == (0.3,)
    assert run.metric_window() == (pytest.approx(0.1), 0.3)


def test_a_sim_time_bag_keeps_its_clock_and_moves_its_events_with_the_axis(force_run, tmp_path):
    scenario, record = force_run
    origin = 2_500_000_000                      # the recorder joined a simulation at 2.5 s
    path = write_user_bag(tmp_path / 'sim.mcap', scenario, record, origin_ns=origin,
                          clock=True)
    run = load_recorded_run(path)
    assert run.configuration[CLOCK] == SIM_TIME
    assert run.columns['t'][0] == 0.0 and run.configuration[TIME_ORIGIN] == origin
    # the plant's events are on the stamps' clock (sim time): recorded as 0.3 s of plant
    # time they are 0.3 - 2.5 s on the bag's axis
    assert run.events == (pytest.approx(0.3 - 2.5),)


def test_the_label_is_the_recorded_controller_not_the_file_name(wall_bag):
    run = load_recorded_run(wall_bag)
    assert run.configuration['described_by'] == 'recorded'
    assert (run.label, run.variant, run.mode) == ('split_eso', 'split_eso', 'force')


@pytest.mark.parametrize('diagnostics, expected', [(True, 'split_eso'), (False, 'split_eso')])
def test_without_configuration_the_label_comes_from_the_topics(force_run, tmp_path,
                                                               diagnostics, expected):
    scenario, record = force_run
    path = write_user_bag(tmp_path / 'force_dob' / 'ladrc.mcap', scenario, record,
                          configuration=False, diagnostics=diagnostics)
    run = load_recorded_run(path)
    assert run.configuration['described_by'] == 'fallback'
    assert run.label == expected        # diagnostics, else the estimate names split_eso has
    assert 'ladrc' not in run.label and 'dob' not in run.label


def test_estimates_shared_by_two_variants_name_both(tmp_path):
    scenario, record = offline_run(dict(_position_spec(), controllers=['gpio']))
    path = write_user_bag(tmp_path / 'eladrc.mcap', scenario, record, configuration=False,
                          diagnostics=False)
    run = load_recorded_run(path)
    assert run.mode == 'position'
    assert run.label == 'gpio or gpio_steady'    # the same estimates: the bag cannot tell


def test_a_bag_that_names_nothing_is_an_unknown_controller_not_its_file(force_run, tmp_path):
    scenario, record = force_run
    record = _without_estimates(record)
    path = write_user_bag(tmp_path / 'model_eso.mcap', scenario, record, configuration=False,
                          diagnostics=False)
    assert load_recorded_run(path).label == 'unknown controller'


def test_a_joint_state_topic_holding_float64_is_one_input_error(tmp_path):
    path = raw_bag(tmp_path / 'float.mcap', [(topic, 'std_msgs/msg/Float64', FLOAT64) for topic
                                             in ('/motor/joint_state', '/load/joint_state')])
    with pytest.raises(InputError, match='/motor/joint_state holds std_msgs/msg/Float64, not '
                                         'sensor_msgs/msg/JointState'):
        load_recorded_run(path)


def test_a_damaged_message_is_one_input_error_naming_the_topic(tmp_path):
    path = raw_bag(tmp_path / 'damaged.mcap',
                   [('/motor/joint_state', 'sensor_msgs/msg/JointState', NOT_CDR)])
    with pytest.raises(InputError, match=r'damaged.mcap: /motor/joint_state: a message is not '
                                         r'a valid sensor_msgs/msg/JointState'):
        load_recorded_run(path)


def test_a_healthy_real_time_run_is_not_diverged(wall_bag):
    """The start transient and two dropped messages leave NaN outputs: not a divergence."""
    run = load_recorded_run(wall_bag)
    assert np.isnan(run.output[:25]).all() and np.isnan(run.output[[200, 377]]).all()
    assert start_transient_end(run.output, run.columns['tau_m']) == 25
    assert divergence_time(run.columns['t'], run.output, run.columns['tau_m']) is None
    metrics = run_metrics(run)
    assert metrics['diverged'] is False and metrics['divergence_time'] is None
    assert math.isfinite(metrics['steady_state_error'])
    assert metrics['overshoot_pct'] == pytest.approx(4.62, abs=0.01)  # the step at 0.1 s


def test_a_diverging_run_is_flagged_where_it_leaves_the_bound(force_run, tmp_path):
    scenario, record = force_run

    def blow_up(t, tau):   # 2 N m growing 10x per 10 ms from 0.35 s: > 1e3 N m from 0.377 s
        tau[t >= 0.35] = 2.0 * 10 ** ((t[t >= 0.35] - 0.35) / 0.01)
        return tau

    path = write_user_bag(tmp_path / 'diverged.mcap', scenario, record,
                          origin_ns=WALL_ORIGIN_NS, transient=20, output_override=blow_up)
    run = load_recorded_run(path)
    metrics = run_metrics(run)
    assert metrics['diverged'] is True
    assert metrics['divergence_time'] == pytest.approx(0.377, abs=1e-9)   # 2*10^2.7 > 1e3


@pytest.mark.parametrize('output, torque, expected', [
    # no loop yet for 3 samples (NaN output), then healthy: not diverged
    ([np.nan, np.nan, np.nan, 0.1, 0.2, 0.1], None, None),
    # the command starts at sample 2; an output spike before it is not judged
    ([5e3, 5e3, 0.1, 0.1, 0.2, 0.1], [np.nan, np.nan, 1, 1, 1, 1], None),
    # a dropped sample (NaN) in the middle is not a divergence
    ([0.1, 0.1, np.nan, 0.1, 0.2, 0.1], None, None),
    # leaving the bound after the transient is, at the first sample beyond it
    ([np.nan, 0.1, 10.0, 2e3, 1e5, np.nan], None, 0.3),
    # infinity is beyond any bound
    ([0.1, 0.1, np.inf, np.nan, np.nan, np.nan], None, 0.2),
])
def test_the_divergence_rule(output, torque, expected):
    t = np.arange(6) * 0.1
    got = divergence_time(t, np.array(output, float), None if torque is None
                          else np.array(torque, float))
    assert got == (None if expected is None else pytest.approx(expected))


def test_an_offline_run_that_diverged_keeps_its_last_known_time():
    """The offline runner leaves NaN rows (t included) after a divergence."""
    t = np.array([0.0, 0.001, 0.002, np.nan, np.nan])
    y = np.array([0.0, 1.0, 2e3, np.nan, np.nan])
    assert divergence_time(t, y) == pytest.approx(0.002)
    assert divergence_time(t, np.array([0.0, 1.0, 2.0, np.nan, np.inf])) == pytest.approx(0.002)


def _position_spec():
    from _report_bags import POSITION
    return POSITION


def _without_estimates(record):
    from dataclasses import replace
    return replace(record, estimate_names=(), estimates=np.zeros((record.steps, 0)))
