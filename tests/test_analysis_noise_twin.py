"""
The control-noise metric of a recorded run (issue 11 item 1): a lockstep bag rebuilds its twin.

``sea_bringup --record`` bags of the simulated plant carry the plant's and the controller's
configurations; :func:`~sea_adrc_ros.tools.analysis.noise_free_twin_torque` reruns that loop
without noise, so ``control_noise_rms`` of the bag equals the offline runner's.
"""
import os
import subprocess
import sys

from conftest import next_domain_id
import numpy as np
import pytest
from sea_adrc_ros.core.runner import noise_free_torque, run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.tools.analysis import noise_free_twin_torque, run_metrics
from sea_adrc_ros.tools.bag_records import load_recorded_run

NOISE = 'config/scenarios/position_noise.yaml'


@pytest.fixture(scope='module')
def noisy_bag(tmp_path_factory):
    out = tmp_path_factory.mktemp('twin') / 'eladrc.mcap'
    env = dict(os.environ, ROS_DOMAIN_ID=str(next_domain_id()))
    done = subprocess.run([sys.executable, '-m', 'sea_adrc_ros.tools.bringup', NOISE,
                           '--controller', 'eladrc', '--duration', '1.5', '--record',
                           str(out)], capture_output=True, text=True, timeout=300, env=env)
    assert done.returncode == 0, done.stderr
    return out


def test_a_lockstep_bag_has_the_offline_control_noise(noisy_bag):
    run = load_recorded_run(noisy_bag)
    scenario = load_scenario(NOISE).with_duration(1.5)
    np.testing.assert_array_equal(run.clean_torque, noise_free_torque(scenario, 'eladrc'))
    offline = run_scenario(scenario, 'eladrc').metrics['control_noise_rms']
    assert run_metrics(run)['control_noise_rms'] == pytest.approx(offline, rel=1e-12)
    assert offline > 1e-3      # the noise is really there


def test_no_twin_without_noise_a_soft_engage_or_a_plant_configuration(noisy_bag):
    run = load_recorded_run(noisy_bag)
    plant, controller = run.configuration['plant'][0], run.configuration['controller'][0]
    config, setpoint = run.configuration['controller_config'], run.columns['setpoint']
    assert noise_free_twin_torque(plant, controller, config, setpoint) is not None
    quiet = dict(plant, noise_std_deg=[0.0, 0.0])
    assert noise_free_twin_torque(quiet, controller, config, setpoint) is None
    soft = dict(controller, soft_engage=True)        # the twin's start would not be the run's
    assert noise_free_twin_torque(plant, soft, config, setpoint) is None
    realtime = dict(plant, timing='realtime')
    assert noise_free_twin_torque(realtime, controller, config, setpoint) is None
    assert noise_free_twin_torque(None, controller, config, setpoint) is None   # a driver's bag
    broken = {k: v for k, v in plant.items() if k != 'sea.I_L'}
    assert noise_free_twin_torque(broken, controller, config, setpoint) is None
