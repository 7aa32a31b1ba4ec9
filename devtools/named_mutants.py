"""
Apply each of issue 13's five named mutants to a scratch copy and list the tests that fail.

Usage: ``.venv/bin/python devtools/named_mutants.py [NAME ...]`` (from the repository root).
Each mutant is a one-line text replacement in ``sea_adrc_ros/core``; the copy gets the
package, the tests, the scenario files and pytest.ini, and the tests listed with the mutant run
on it (the mutation run's selection, ``setup.cfg [mutmut]``, contains all of them).
"""
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile

ROOT = Path(__file__).resolve().parents[1]
MUTANTS = {
    'watchdog_20x_late': (
        'sea_adrc_ros/core/safety.py', 'return now - last_step > timeout',
        'return now - last_step > 20 * timeout', ['tests/test_core_safety.py']),
    'timer_staleness_min_to_max': (
        'sea_adrc_ros/core/safety.py', 'return now - min(motor_received, load_received)',
        'return now - max(motor_received, load_received)', ['tests/test_core_safety.py']),
    'dob_coupling_sign': (
        'sea_adrc_ros/core/laws.py', ', -p.k / p.N * q0, -q0]', ', +p.k / p.N * q0, -q0]',
        ['tests/test_core_closed_loop.py', 'tests/test_core_controllers.py',
         'tests/test_core_observers.py']),
    'steady_state_error_first_10_percent': (
        'sea_adrc_ros/core/metrics.py', 'np.mean(e[-n_tail:])', 'np.mean(e[:n_tail])',
        ['tests/test_core_metrics.py', 'tests/test_core_scenario_runner.py']),
    'ladrc_without_f_hat': (
        'sea_adrc_ros/core/variants.py', 'np.array([-k1, -k2, -1.0]) / b',
        'np.array([-k1, -k2, 0.0]) / b',
        ['tests/test_core_closed_loop.py', 'tests/test_core_controllers.py']),
}


def check(name):
    """Return ``(failed test ids, pytest summary line)`` for one named mutant."""
    path, old, new, tests = MUTANTS[name]
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        for item in ('sea_adrc_ros', 'tests', 'config'):
            shutil.copytree(ROOT / item, scratch / item,
                            ignore=shutil.ignore_patterns('__pycache__'))
        shutil.copy(ROOT / 'pytest.ini', scratch)
        source = (scratch / path).read_text()
        if source.count(old) != 1:
            raise SystemExit(f'{name}: {old!r} not found once in {path}')
        (scratch / path).write_text(source.replace(old, new))
        done = subprocess.run([sys.executable, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                               '-p', 'no:randomly', '--tb=no', '-rf', *tests], cwd=scratch,
                              capture_output=True, text=True, timeout=1800)
    failed = [line.split()[1] for line in done.stdout.splitlines()
              if line.startswith('FAILED ')]
    return failed, done.stdout.strip().splitlines()[-1]


def main(names):
    for name in names or MUTANTS:
        failed, summary = check(name)
        print(f'{name}: {"KILLED" if failed else "SURVIVED"} ({summary})')
        for test in failed:
            print(f'    {test}')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
