"""
Isolation from other ROS graphs on the machine (issue 8 item 6).

``tests/conftest.py`` runs a foreign graph (a latched setpoint of 0.7 and a real-time plant
on the package's topic names) for the whole session. Here: it is really there and on none
of the tests' domains; a lockstep run beside it equals the offline runner exactly; a run on
its domain stops with a loud error naming the foreign publishers; ``make demo``'s
isolation picks a free, locked domain with discovery limited to this host.
"""
import os
import subprocess
import sys
import time

import conftest
from conftest import bound_udp_ports, domain_in_use
import numpy as np
import pytest
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.ros.domain import isolate_environment
from sea_adrc_ros.tools.bringup import ForeignGraphError, run_ros_scenario

SCENARIO = 'config/scenarios/force_nominal.yaml'


def _wait_in_use(domain_id, timeout=30.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if domain_in_use(domain_id, bound_udp_ports()):
            return True
        time.sleep(0.1)
    return False


@pytest.fixture
def foreign(foreign_graph):
    if foreign_graph is None:
        pytest.fail('the foreign graph is off (SEA_TEST_FOREIGN_GRAPH=0): this test needs it')
    assert foreign_graph.alive()
    assert _wait_in_use(foreign_graph.domain_id), 'the foreign graph never joined its domain'
    return foreign_graph


def test_the_foreign_graph_runs_on_a_domain_no_test_uses(foreign, domain_id):
    assert foreign.domain_id not in conftest._pool
    assert domain_id != foreign.domain_id
    assert int(os.environ['ROS_DOMAIN_ID']) != foreign.domain_id


def test_a_run_beside_the_foreign_graph_equals_the_offline_runner(foreign, domain_id):
    scenario = load_scenario(SCENARIO)
    ros = run_ros_scenario(scenario, 'model_eso', duration=0.5, domain_id=domain_id)
    offline = run_scenario(scenario.with_duration(0.5), 'model_eso')
    for name in ('tau_m', 'theta_m', 'theta_l'):
        np.testing.assert_array_equal(ros.columns[name], offline.columns[name], err_msg=name)


def test_a_run_on_the_foreign_graphs_domain_stops_loudly(foreign):
    scenario = load_scenario(SCENARIO)
    with pytest.raises(ForeignGraphError) as error:
        run_ros_scenario(scenario, 'ladrc', duration=0.2, domain_id=foreign.domain_id)
    text = str(error.value)
    assert f'ROS domain {foreign.domain_id}' in text
    assert 'already has DDS participants of another program' in text


def test_isolate_environment_keeps_an_explicit_domain_and_limits_discovery():
    environ = {'ROS_DOMAIN_ID': '17'}
    assert isolate_environment(environ) == 17
    assert environ == {'ROS_DOMAIN_ID': '17', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    environ = {'ROS_DOMAIN_ID': '3', 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    isolate_environment(environ)
    assert environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'      # an explicit choice


def test_the_demo_picks_a_free_locked_domain_beside_the_foreign_graph(foreign, tmp_path):
    """A child process (as ``make demo``): never the foreign graph's domain, never 0..101."""
    env = {k: v for k, v in os.environ.items()
           if k not in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    code = ('from sea_adrc_ros.ros.domain import isolate_environment; import os; '
            'd = isolate_environment(); '
            'print(d, os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"], flush=True)')
    out = subprocess.run([sys.executable, '-c', code], env=env, capture_output=True,
                         text=True, timeout=60, check=True).stdout.split()
    chosen = int(out[0])
    assert out[1] == 'LOCALHOST'
    assert chosen != foreign.domain_id and chosen >= 102
    assert chosen not in conftest._pool           # this session's ids are locked


@pytest.mark.parametrize('duration', [0.0, -1.0, float('inf'), float('nan')])
def test_a_run_needs_a_positive_duration(duration, capsys):
    from sea_adrc_ros.core.errors import InputError
    from sea_adrc_ros.tools.demo import main as demo_main
    with pytest.raises(InputError, match='duration must be a positive'):
        run_ros_scenario(load_scenario(SCENARIO), 'ladrc', duration=duration)
    assert demo_main(['--duration', str(duration), '--out', '/nonexistent/x']) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--duration must be a positive' in err[0]
