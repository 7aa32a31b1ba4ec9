"""
Run tests several times in new random orders with CPU-burning processes beside them (issue 13).

Each run is ``python -m pytest -q -p no:cacheprovider -p randomly --randomly-seed=S TESTS``
with its own seed, while ``--burners`` processes (default 2, one per core here) spin at
normal priority for the whole run. Prints one line per run (seed, passed/failed counts,
wall time) and a summary; exits 1 if any run failed. The failing tests' names are printed
with the seed that repeats the order.

Usage: ``devtools/stress.py [--runs 5] [--burners 2] [--seed S0] [TESTS ...]`` (default: the
tests issue 13 calls fragile: the domain ids, lockstep = offline, record -> replay, replay
timing, the process-level safety tests). ``make stress`` runs it with the defaults;
``make stress STRESS_TESTS=tests`` on the whole suite.
"""
import argparse
import multiprocessing
import os
from pathlib import Path
import re
import subprocess
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
FRAGILE = ('tests/test_domain_ids.py', 'tests/test_isolation.py',
           'tests/test_integration_bringup.py', 'tests/test_record_replay_loop.py',
           'tests/test_replay_node.py', 'tests/test_replay_schedule.py',
           'tests/test_safety_processes.py', 'tests/test_integration_multi.py')
SUMMARY = re.compile(r'(\d+) (passed|failed|error|errors|skipped)')


def burn(stop):
    """Spin until ``stop`` is set (one core's worth of load at normal priority)."""
    x = 0
    while not stop.is_set():
        for _ in range(100000):
            x = (x * 1103515245 + 12345) & 0xFFFFFFFF


def main(argv=None) -> int:
    """Run the selection ``--runs`` times beside ``--burners`` spinning processes."""
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--runs', type=int, default=5, help='how many runs (default 5)')
    parser.add_argument('--burners', type=int, default=2,
                        help='CPU-burning processes beside each run (default 2)')
    parser.add_argument('--seed', type=int, default=int(time.time()) % 100000,
                        help='seed of the first run; run i uses seed + i')
    parser.add_argument('tests', nargs='*', default=list(FRAGILE),
                        help='test files or node ids (default: the fragile tests)')
    args = parser.parse_args(argv)
    python = sys.executable
    results = []
    for i in range(args.runs):
        seed = args.seed + i
        stop = multiprocessing.Event()
        burners = [multiprocessing.Process(target=burn, args=(stop,), daemon=True)
                   for _ in range(args.burners)]
        for b in burners:
            b.start()
        start = time.monotonic()
        try:
            done = subprocess.run([python, '-m', 'pytest', '-q', '-p', 'no:cacheprovider',
                                   '-p', 'randomly', f'--randomly-seed={seed}', *args.tests],
                                  cwd=ROOT, capture_output=True, text=True,
                                  env=dict(os.environ))
        finally:
            stop.set()
            for b in burners:
                b.join(5)
                if b.is_alive():
                    b.terminate()
        wall = time.monotonic() - start
        counts = {kind: int(n) for n, kind in SUMMARY.findall(done.stdout.splitlines()[-1]
                                                              if done.stdout else '')}
        failed = [line for line in done.stdout.splitlines() if line.startswith('FAILED')
                  or line.startswith('ERROR')]
        ok = done.returncode == 0
        results.append(ok)
        errors = counts.get('error', 0) + counts.get('errors', 0)
        print(f'run {i + 1}/{args.runs}: seed {seed}, {counts.get("passed", 0)} passed, '
              f'{counts.get("failed", 0)} failed, {errors} errors, {wall:.0f} s, '
              f'{args.burners} burners: {"PASS" if ok else "FAIL"}', flush=True)
        for line in failed:
            print(f'    {line}')
        if not ok and not failed:
            print('\n'.join('    ' + line for line in (done.stdout + done.stderr)
                            .splitlines()[-15:]))
    print(f'{sum(results)}/{len(results)} runs passed')
    return 0 if all(results) else 1


if __name__ == '__main__':
    raise SystemExit(main())
