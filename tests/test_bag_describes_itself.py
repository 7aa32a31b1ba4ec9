"""
Bags describe themselves.

The controller and the plant publish their configuration (latched), the recorder keeps it,
and the loader, the report and sea_reeval take mode, variant, rate, model and disturbance
events from it, not from the file name or the stamps.
"""
from dataclasses import replace
import json
import math
from pathlib import Path

from conftest import next_domain_id
import numpy as np
import pytest
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.tools.analysis import reevaluate
from sea_adrc_ros.tools.bag_records import load_recorded_run
from sea_adrc_ros.tools.bringup import run_ros_scenario
from sea_adrc_ros.tools.report import make_report

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """Record a force run with a 100x load-inertia error in the controller, misleadingly named."""
    root = tmp_path_factory.mktemp('bags')
    scenario = replace(load_scenario(SCENARIOS / 'force_inertia_mismatch.yaml'), duration=0.4,
                       load_torque={'type': 'step', 'time': 0.3, 'final': 0.5},
                       setpoint={'type': 'step', 'time': 0.1, 'final': 1.0})
    path = root / 'position_gpio' / 'eladrc.mcap'        # every word of it is wrong
    path.parent.mkdir()
    ros = run_ros_scenario(scenario, 'split_eso', record=str(path),
                           domain_id=next_domain_id())
    return scenario, path, ros


def test_the_loader_takes_the_run_from_the_recorded_configuration(bags):
    scenario, path, ros = bags
    run = load_recorded_run(path)
    assert run.configuration['described_by'] == 'recorded'
    assert (run.mode, run.variant, run.label) == ('force', 'split_eso', 'split_eso')
    assert run.rate == 1000.0                              # configured, not inferred
    assert run.model.I_L == pytest.approx(100 * scenario.plant.I_L)   # the mismatch
    assert run.events == (0.3,)                            # the plant's load step
    assert run.controller == 'split_eso'
    # the same metric window as the ROS run's own record: same metrics
    for key in ('rms_error', 'overshoot_pct', 'disturbance_peak_error', 'effort_rms'):
        a, b = run.compute_metrics()[key], ros.metrics[key]
        assert a == pytest.approx(b, rel=1e-9) or (math.isnan(a) and math.isnan(b)), key


def test_the_load_torque_estimate_uses_the_recorded_model(bags):
    _, path, _ = bags
    run = load_recorded_run(path)
    hat = run.estimate('tau_load_hat')
    np.testing.assert_allclose(run.load_torque_estimate, hat)
    np.testing.assert_allclose(hat, run.model.I_L * run.estimate('f2'), rtol=1e-12)


def test_report_labels_and_reeval_come_from_the_bag(bags, tmp_path):
    _, path, _ = bags
    results = make_report([path], tmp_path, progress=None)
    assert list(results['position_gpio']) == ['split_eso']  # recorded, not the file name
    report = (tmp_path / 'report.md').read_text()
    assert '| split_eso |' in report and 'eladrc' not in report
    run = load_recorded_run(path)
    config = run.configuration['controller_config']
    same = reevaluate(run, config)                          # the recorded config runs
    assert same['config'].rate == 1000.0
    np.testing.assert_allclose(same['tau_new'], run.columns['tau_m'], rtol=1e-9, atol=1e-12)


def test_a_bag_without_configuration_falls_back_as_documented(tmp_path):
    scenario = replace(load_scenario(SCENARIOS / 'position_nominal.yaml'), duration=0.05)
    path = tmp_path / 'force_dob.mcap'
    topics = ['motor/joint_state', 'load/joint_state', 'setpoint', 'motor/torque_command',
              'controller/estimates', 'plant/true_state', '/clock']
    from sea_adrc_ros.tools.bringup import compose
    import rclpy
    from rclpy.context import Context
    from sea_adrc_ros.nodes.recorder_node import make_recorder
    context = Context()
    rclpy.init(context=context, domain_id=next_domain_id())
    try:
        comp = compose(scenario, 'gpio', context, log=True)   # estimates published
        comp.recorder = make_recorder(context, str(path), topics=topics, use_sim_time=True)
        comp.executor.add_node(comp.recorder)
        try:
            comp.run()
        finally:
            comp.destroy()
    finally:
        rclpy.try_shutdown(context=context)
    run = load_recorded_run(path)
    assert run.configuration['described_by'] == 'fallback'
    assert run.mode == 'position'          # from the estimates (f2'), not from 'force_dob'
    assert run.rate == pytest.approx(1000.0)
    assert json.loads(json.dumps(run.configuration['topics']))
