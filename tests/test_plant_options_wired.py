"""A scenario's plant friction and command delay reach the offline runner and the ROS plant."""
from dataclasses import replace

import numpy as np
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.tools.bringup import plant_parameters


def test_friction_and_delay_change_the_offline_run_and_reach_the_plant_node():
    base = load_scenario('config/scenarios/force_nominal.yaml').with_duration(0.5)
    rough = replace(base, coulomb_friction=5e-4, command_delay=3e-4)
    plain = run_scenario(base, 'model_eso', clean_twin=False)
    changed = run_scenario(rough, 'model_eso', clean_twin=False)
    assert not np.allclose(plain.columns['theta_m'], changed.columns['theta_m'], atol=1e-9)
    values = {p.name: p.value for p in plant_parameters(rough)}
    assert values['coulomb_friction'] == 5e-4 and values['command_delay'] == 3e-4
