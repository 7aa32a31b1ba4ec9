"""
The mutation-score summary (``devtools/mutation_summary.py``) on a small synthetic mutmut tree.

Pins what the docs' score rests on: killed / accepted / other counts, the stratified sample
of the mutants without a result (reproducible from its seed) and the sample's kill rate with
its Wilson interval (checked against the closed form for 9 of 10 and 0 of 10).
"""
import importlib.util
import json
from pathlib import Path
import subprocess
import sys

import pytest

TOOL = Path(__file__).resolve().parents[1] / 'devtools' / 'mutation_summary.py'
SPEC = importlib.util.spec_from_file_location('mutation_summary', TOOL)
summary = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(summary)


def mutant(module, number):
    return f'sea_adrc_ros.core.{module}.x_f__mutmut_{number}'


def write_tree(root: Path, codes: dict):
    """Write ``mutants/sea_adrc_ros/core/<module>.py.meta`` files with these exit codes."""
    by_module = {}
    for name, code in codes.items():
        by_module.setdefault(name.split('.')[2], {})[name] = code
    for module, module_codes in by_module.items():
        meta = root / 'mutants' / 'sea_adrc_ros' / 'core' / f'{module}.py.meta'
        meta.parent.mkdir(parents=True, exist_ok=True)
        meta.write_text(json.dumps({'exit_code_by_key': module_codes}))


def test_wilson_interval_matches_the_closed_form():
    # 9 of 10: p = 0.9, z = 1.96 -> (0.5958, 0.9821); 0 of 10 -> (0, 0.2775)
    assert summary.wilson_interval(9, 10) == pytest.approx((0.59585, 0.98212), abs=1e-5)
    assert summary.wilson_interval(0, 10) == pytest.approx((0.0, 0.27754), abs=1e-5)
    assert summary.wilson_interval(0, 0) == (0.0, 1.0)


def test_stratified_sample_takes_a_fraction_of_each_module_at_least_five():
    names = [mutant('big', i) for i in range(200)] + [mutant('small', i) for i in range(7)] \
        + [mutant('tiny', i) for i in range(3)]
    sample = summary.stratified_sample(names, 0.1, seed=4)
    modules = [name.split('.')[2] for name in sample]
    assert modules.count('big') == 20 and modules.count('small') == 5
    assert modules.count('tiny') == 3
    assert sample == summary.stratified_sample(list(reversed(names)), 0.1, seed=4)
    assert sample != summary.stratified_sample(names, 0.1, seed=5)
    assert set(sample) <= set(names) and len(set(sample)) == len(sample)


def test_summary_counts_writes_a_sample_of_the_missing_and_rates_a_sampled_set(tmp_path):
    codes = {mutant('a', i): 1 for i in range(1, 10)}           # 9 killed
    codes.update({mutant('a', 10): 0, mutant('a', 11): 0})      # 2 survivors
    codes.update({mutant('b', i): None for i in range(1, 21)})   # 20 without a result
    write_tree(tmp_path, codes)
    docs = tmp_path / 'testing.md'
    docs.write_text(f'* equivalent (1): `{mutant("a", 10)}`.\n')
    missing = tmp_path / 'missing.txt'
    sampled = tmp_path / 'sampled.txt'
    sampled.write_text(''.join(f'{mutant("a", i)}\n' for i in (1, 2, 3, 10, 11))
                       + f'{mutant("b", 1)}\n')
    out = subprocess.run([sys.executable, str(TOOL), str(tmp_path), str(docs), '--missing',
                          str(missing), '--sample', '0.25', '--seed', '3', '--sampled',
                          str(sampled)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr       # 9 of the 10 non-accepted: the 90 % target
    lines = out.stdout.splitlines()
    assert '| **all** | 31 | 20 | 0 | 9 (0) | 1 | 1 | **90.0 %** |' in lines
    assert f'  {mutant("a", 11)}  [0]' in lines
    # 5 of the 6 sampled have a result: 3 killed, 1 accepted, 1 other -> 3 of 4, 75 %
    low, high = summary.wilson_interval(3, 4)
    assert (f'sample {sampled}: 5 of 6 with a result: 3 killed, 1 accepted, 1 other '
            f'survivors; kill rate of the non-accepted 75.0 % (95 % Wilson interval '
            f'{100 * low:.1f}-{100 * high:.1f} %)') in lines
    written = missing.read_text().split()
    assert written == summary.stratified_sample([mutant('b', i) for i in range(1, 21)],
                                                0.25, seed=3)
    assert len(written) == 5
    codes[mutant('a', 9)] = 0                   # one kill fewer: 8 of 10, below the target
    write_tree(tmp_path, codes)
    assert subprocess.run([sys.executable, str(TOOL), str(tmp_path), str(docs)],
                          capture_output=True).returncode == 1


@pytest.mark.parametrize('arguments, message', [
    (['{root}', '--sample', 'abc', '--missing', 'm.txt'], "--sample: not a float: 'abc'"),
    (['{root}', '--sample', '2', '--missing', 'm.txt'], '--sample must be in (0, 1], got 2'),
    (['{root}', '--missing'], '--missing needs a value'),
    (['{root}', '--fill-from', '{root}/nowhere'],
     '{root}/nowhere: no mutants/ folder (not the root of a mutmut run)'),
    (['{root}'], '{root}/mutants/sea_adrc_ros/core/a.py.meta: not a mutmut result file'),
])
def test_bad_arguments_and_damaged_results_are_one_line_and_exit_1(
        tmp_path, arguments, message):
    write_tree(tmp_path, {mutant('a', 1): 1})
    if 'not a mutmut result file' in message:
        (tmp_path / 'mutants' / 'sea_adrc_ros' / 'core' / 'a.py.meta').write_text('{bad')
    out = subprocess.run([sys.executable, str(TOOL)]
                         + [a.format(root=tmp_path) for a in arguments],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 1
    lines = out.stderr.splitlines()
    assert len(lines) == 1 and 'Traceback' not in out.stderr
    assert lines[0].startswith(f'mutation_summary.py: error: {message.format(root=tmp_path)}')
