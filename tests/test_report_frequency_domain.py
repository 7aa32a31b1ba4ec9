"""
sea_report's frequency-domain section (issue 11, item 6).

Per group, the predicted loop of every recorded controller as a margins table, a Bode
figure and ``frequency_domain.json``.
"""
import json

from _report_bags import offline_run, POSITION, write_user_bag
import pytest
from sea_adrc_ros.core import lti
from sea_adrc_ros.tools.report import make_report


@pytest.mark.parametrize('spec', [None, POSITION])
def test_each_group_gets_a_margins_table_and_a_bode_figure(spec, tmp_path):
    scenario, record = offline_run(spec) if spec else offline_run()
    path = write_user_bag(tmp_path / 'bags' / 'bench' / 'run.mcap', scenario, record)
    make_report([path], tmp_path / 'out', progress=None)
    text = (tmp_path / 'out' / 'report.md').read_text()
    assert '### bench: frequency domain (predicted)' in text
    for key in ('| gain_margin_db |', '| phase_margin_deg |', '| sensitivity_peak |',
                '| stable_I_L_factor |'):
        assert key in text
    assert (tmp_path / 'out' / 'figures' / 'bench_bode.png').stat().st_size > 10_000
    assert '![bench Bode](figures/bench_bode.png)' in text
    predicted = json.loads((tmp_path / 'out' / 'frequency_domain.json').read_text())
    # the recorded configuration, analysed again here, gives the same figures
    expected = lti.analyze(scenario.controller_config(record.variant), scenario.plant)
    mine = predicted['bench'][record.variant]
    assert mine['stable'] is True
    assert mine['phase_margin_deg'] == pytest.approx(expected['phase_margin_deg'])
    assert mine['stable_I_L_factor'] == pytest.approx(expected['stable_I_L_factor'])


def test_a_bag_without_its_configuration_is_named_not_analysed(tmp_path):
    scenario, record = offline_run()
    path = write_user_bag(tmp_path / 'bags' / 'bare' / 'run.mcap', scenario, record,
                          configuration=False)
    make_report([path], tmp_path / 'out', progress=None)
    text = (tmp_path / 'out' / 'report.md').read_text()
    assert 'No recorded controller configuration (not analysed)' in text
    assert not (tmp_path / 'out' / 'figures' / 'bare_bode.png').exists()
