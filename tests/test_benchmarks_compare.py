"""benchmarks/compare.py: lines matched by label, medians of interleaved runs, ratios."""
import importlib.util
from pathlib import Path
import subprocess
import sys

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / 'benchmarks' / 'compare.py'
_spec = importlib.util.spec_from_file_location('bench_compare', SCRIPT)
compare_module = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare_module)


def test_a_line_is_labelled_by_its_text_without_numbers():
    text = ('controller  us/step\n'
            'force ladrc   4   2.50  1.2e-3\n'
            'K = 12      10.00\n'
            'K = 12      11.00\n')
    figures = compare_module.parse_figures(text)
    assert figures == {'force ladrc # # #': [4.0, 2.5, 1.2e-3],
                       'K = # #': [12.0, 10.0], 'K = # # (2)': [12.0, 11.0]}


def test_medians_and_ratios_come_from_lines_both_trees_print():
    base = [{'a #': [2.0], 'only base #': [1.0]}, {'a #': [4.0]}, {'a #': [3.0]}]
    base[1]['only base #'] = base[2]['only base #'] = [1.0]
    cand = [{'a #': [6.0]}, {'a #': [1.5]}, {'a #': [1.5]}]
    rows = compare_module.compare(base, cand)
    assert rows == [('a #', [(3.0, 1.5, 0.5)])]


def test_a_zero_baseline_gives_a_nan_ratio_not_an_exception():
    (label, [(b, c, ratio)]), = compare_module.compare([{'x #': [0.0]}], [{'x #': [1.0]}])
    assert (label, b, c) == ('x #', 0.0, 1.0) and ratio != ratio


@pytest.mark.parametrize('argv, says', [
    (['--baseline', '/nonexistent/tree', 'bench_core.py'], 'no benchmarks/ folder there'),
    (['--baseline', '.', '--repeats', '0', 'bench_core.py'], '--repeats must be at least 1'),
    (['--baseline', '.', 'bench_nothing.py'], 'bench_nothing.py does not exist'),
])
def test_bad_arguments_end_in_one_line_and_exit_1(argv, says):
    done = subprocess.run([sys.executable, str(SCRIPT), *argv], capture_output=True, text=True,
                          cwd=str(SCRIPT.parents[1]), timeout=60)
    assert done.returncode == 1
    assert done.stderr.count('\n') == 1 and says in done.stderr, done.stderr
