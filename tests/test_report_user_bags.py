"""
``sea_report`` reads user bags right (issue 9, item 5; docs/reports.md).

Bags written with the project's own writer (tests/_report_bags.py): a real-time run on the
wall clock with a start transient, sim-time runs, bags of one variant with different
tunings, a position run. Every check is on what the report writes: ``metrics.json``,
``report.md``, and what each figure shows (:func:`plot_runs`' return value).
"""
import json

from _report_bags import offline_run, POSITION, WALL_ORIGIN_NS, write_user_bag
import pytest
from sea_adrc_ros.tools.bag_records import load_recorded_run
from sea_adrc_ros.tools.plotting import plot_runs
from sea_adrc_ros.tools.report import make_report


@pytest.fixture(scope='module')
def force_run():
    """Run split_eso offline for 0.5 s (force: setpoint step at 0.1 s, load step at 0.3 s)."""
    return offline_run()


@pytest.fixture(scope='module')
def wall_bag(force_run, tmp_path_factory):
    """Record the run in real time: wall-clock stamps, a start transient, two drops."""
    scenario, record = force_run
    return write_user_bag(tmp_path_factory.mktemp('user') / 'bench' / 'run1.mcap', scenario,
                          record, origin_ns=WALL_ORIGIN_NS, transient=20, truth_delay=5,
                          dropped_truth=(200, 377))


def test_a_healthy_real_time_run_is_neither_diverged_nor_on_an_epoch_axis(wall_bag, tmp_path):
    results = make_report([wall_bag], tmp_path, progress=None)
    metrics = results['bench']['split_eso']
    assert metrics['diverged'] is False and metrics['divergence_time'] is None
    assert metrics['commands_missing'] == 20
    report = (tmp_path / 'report.md').read_text()
    assert '| split_eso |' in report and '| no |' in report.split('| split_eso |')[1]
    assert 'run1' not in report
    assert 'wall clock (first sample 2026-12-14T22:29:20.000Z)' in report
    shown = plot_runs([load_recorded_run(wall_bag)], tmp_path / 'again.png')
    low, high = shown['time_range']
    assert -0.05 < low < 0.0 and 0.5 < high < 0.55          # seconds from the first sample
    assert shown['labels'] == ['setpoint', 'split_eso']     # no "(diverged at ...)"
    assert shown['clock'] == 'wall clock'


def test_a_run_that_diverges_is_labelled_with_its_time_from_the_first_sample(force_run,
                                                                             tmp_path):
    scenario, record = force_run

    def blow_up(t, tau):   # 2 N m growing 10x per 10 ms from 0.35 s: > 1e3 N m from 0.377 s
        tau[t >= 0.35] = 2.0 * 10 ** ((t[t >= 0.35] - 0.35) / 0.01)
        return tau

    path = write_user_bag(tmp_path / 'bags' / 'bench' / 'bad.mcap', scenario, record,
                          origin_ns=WALL_ORIGIN_NS, transient=20, output_override=blow_up)
    results = make_report([path], tmp_path / 'out', progress=None)
    assert results['bench']['split_eso']['divergence_time'] == pytest.approx(0.377)
    assert '| at 0.377 s |' in (tmp_path / 'out' / 'report.md').read_text()
    shown = plot_runs([load_recorded_run(path)], tmp_path / 'bad.png')
    assert shown['labels'][1] == 'split_eso (diverged at 0.38 s)'


def test_sim_time_and_wall_clock_bags_get_separate_figures(force_run, wall_bag, tmp_path):
    scenario, record = force_run
    folder = wall_bag.parent
    sim = write_user_bag(folder.parent / 'mixed' / 'sim.mcap', scenario, record)
    wall = folder.parent / 'mixed' / 'wall.mcap'
    wall.write_bytes(wall_bag.read_bytes())
    results = make_report([sim, wall], tmp_path, progress=None)
    assert set(results) == {'mixed (sim time)', 'mixed (wall clock)'}
    assert (tmp_path / 'figures' / 'mixed_sim_time.png').stat().st_size > 10000
    assert (tmp_path / 'figures' / 'mixed_wall_clock.png').stat().st_size > 10000
    report = (tmp_path / 'report.md').read_text()
    assert 'figures/mixed_sim_time.png' in report and 'figures/mixed_wall_clock.png' in report
    with pytest.raises(ValueError, match='different clocks'):
        plot_runs([load_recorded_run(sim), load_recorded_run(wall)], tmp_path / 'no.png')


def test_bags_of_one_variant_are_told_apart_by_their_recorded_settings(tmp_path):
    bags = []
    for bandwidth in (40.0, 60.0):
        scenario, record = offline_run(observer_bandwidth=bandwidth)
        bags.append(write_user_bag(tmp_path / 'tuning' / f'eladrc_{int(bandwidth)}.mcap',
                                   scenario, record))
    results = make_report(bags, tmp_path / 'out', progress=None)
    assert list(results['tuning']) == ['split_eso (observer_bandwidth=40.0)',
                                       'split_eso (observer_bandwidth=60.0)']
    assert 'eladrc' not in (tmp_path / 'out' / 'report.md').read_text()


def test_identical_runs_are_numbered_not_named_after_their_files(force_run, tmp_path):
    scenario, record = force_run
    bags = [write_user_bag(tmp_path / 'twice' / f'{name}.mcap', scenario, record)
            for name in ('model_eso', 'ladrc')]
    results = make_report(bags, tmp_path / 'out', progress=None)
    assert list(results['twice']) == ['split_eso #1', 'split_eso #2']


@pytest.mark.parametrize('spec, unit', [(None, 'N m'), (POSITION, 'rad')])
def test_every_metric_column_carries_its_unit(spec, unit, tmp_path):
    scenario, record = offline_run(spec) if spec else offline_run()
    path = write_user_bag(tmp_path / 'bags' / 'bench' / 'run.mcap', scenario, record)
    make_report([path], tmp_path / 'out', progress=None)
    header = next(line for line in (tmp_path / 'out' / 'report.md').read_text().splitlines()
                  if line.startswith('| controller |'))
    titles = [cell.strip() for cell in header.strip('|').split('|')][1:]
    assert titles == [f'RMS err [{unit}]', f'peak err [{unit}]', 'overshoot [%]',
                      'settle [s]', f'ss err [{unit}]', f'dist peak [{unit}]',
                      'effort RMS [N m]', 'dτ RMS [N m]', 'u noise RMS [N m]', 'diverged']
    written = json.loads((tmp_path / 'out' / 'metrics.json').read_text())
    assert set(written['bench']) == {record.variant}
