r"""
Run benchmarks of this tree and of another checkout side by side, interleaved, in one run.

A speed claim "within 10 % of today's" or "0.4x today's" needs both figures from the same
run on the same machine, since the VM's timer jitter moves a figure by about one point between
runs minutes apart. This script runs each named benchmark script of both trees alternately
(baseline, candidate, baseline, candidate, ...), ``--repeats`` times each, every run a fresh
process with ``PYTHONPATH`` set to its tree, and compares the medians line by line.

Lines are matched by their text with the numbers taken out (``force ladrc  # # #``), so both
trees' scripts must print the same labels; a line that only one tree prints is listed apart.
For every matched line, each number's median over the repeats is printed for both trees with
the ratio candidate / baseline.

Usage::

    git worktree add /tmp/main-today main     # or: git clone . /tmp/main-today
    python benchmarks/compare.py --baseline /tmp/main-today bench_core.py -- --repeats 3
    BENCH_LOOPS=two_processes python benchmarks/compare.py \
        --baseline /tmp/main-today bench_realtime.py

Arguments after ``--`` go to every benchmark script; ``BENCH_*`` variables pass through.
"""
import argparse
import os
from pathlib import Path
import re
import statistics
import subprocess
import sys

HERE = Path(__file__).resolve().parents[1]
NUMBER = re.compile(r'[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?')


def parse_figures(text: str) -> dict:
    """
    Return ``{label: [numbers]}`` for every line of a benchmark's output that has numbers.

    The label is the line with each number replaced by ``#`` and white space folded; a label
    seen twice gets `` (2)``, ``(3)``, ... so that repeated rows stay apart.
    """
    figures = {}
    for line in text.splitlines():
        numbers = [float(n) for n in NUMBER.findall(line)]
        if not numbers:
            continue
        label = ' '.join(NUMBER.sub('#', line).split())
        key, n = label, 1
        while key in figures:
            n += 1
            key = f'{label} ({n})'
        figures[key] = numbers
    return figures


def run_script(tree: Path, script: str, args, timeout: float) -> str:
    """Run ``tree/benchmarks/script`` with ``PYTHONPATH=tree``; return its standard output."""
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONUNBUFFERED='1')
    done = subprocess.run([sys.executable, str(tree / 'benchmarks' / script), *args],
                          cwd=str(tree), env=env, capture_output=True, text=True,
                          timeout=timeout)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ['(no output)']
        raise RuntimeError(f'{tree.name}/benchmarks/{script} exited {done.returncode}: '
                           f'{tail[0]}')
    return done.stdout


def compare(runs_base, runs_cand) -> list:
    """
    Return the comparison rows of two lists of parsed runs (one dict per repeat).

    Each row is ``(label, [(median_base, median_candidate, ratio), ...])`` for a label both
    trees printed with the same count of numbers in every repeat; the ratio is candidate /
    baseline (``nan`` where the baseline's median is 0).
    """
    rows = []
    for label in runs_base[0]:
        if not all(label in r for r in runs_base + runs_cand):
            continue
        width = len(runs_base[0][label])
        if any(len(r[label]) != width for r in runs_base + runs_cand):
            continue
        cells = []
        for i in range(width):
            b = statistics.median(r[label][i] for r in runs_base)
            c = statistics.median(r[label][i] for r in runs_cand)
            cells.append((b, c, c / b if b else float('nan')))
        rows.append((label, cells))
    return rows


def main(argv=None) -> int:
    """Entry point: parse the command line, run interleaved, print the comparison."""
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = []
    if '--' in argv:
        cut = argv.index('--')
        argv, extra = argv[:cut], argv[cut + 1:]
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument('--baseline', required=True, type=Path,
                        help='a checkout of the commit to compare with (its own benchmarks/)')
    parser.add_argument('--repeats', type=int, default=3,
                        help='runs of each tree, interleaved (default 3)')
    parser.add_argument('--timeout', type=float, default=1800.0,
                        help='[s] longest run of one script (default 1800)')
    parser.add_argument('scripts', nargs='+', help='benchmark scripts, e.g. bench_core.py')
    args = parser.parse_args(argv)
    base = args.baseline.resolve()
    if not (base / 'benchmarks').is_dir():
        print(f'compare: error: --baseline {args.baseline}: no benchmarks/ folder there',
              file=sys.stderr)
        return 1
    if args.repeats < 1:
        print(f'compare: error: --repeats must be at least 1, got {args.repeats}',
              file=sys.stderr)
        return 1
    for script in args.scripts:
        for tree in (base, HERE):
            if not (tree / 'benchmarks' / script).is_file():
                print(f'compare: error: {tree}/benchmarks/{script} does not exist',
                      file=sys.stderr)
                return 1
    code = 0
    for script in args.scripts:
        runs = {base: [], HERE: []}
        try:
            for r in range(args.repeats):
                for tree in (base, HERE) if r % 2 == 0 else (HERE, base):
                    print(f'[{script}: repeat {r + 1}/{args.repeats}, {tree}]',
                          file=sys.stderr, flush=True)
                    runs[tree].append(parse_figures(run_script(tree, script, extra,
                                                               args.timeout)))
        except (RuntimeError, subprocess.TimeoutExpired) as exc:
            print(f'compare: error: {exc}', file=sys.stderr)
            code = 1
            continue
        print(f'== {script}: medians of {args.repeats} interleaved runs; baseline {base}, '
              f'candidate {HERE}; ratio = candidate / baseline')
        for label, cells in compare(runs[base], runs[HERE]):
            shown = '  '.join(f'{b:.4g} -> {c:.4g} ({ratio:.2f}x)' for b, c, ratio in cells)
            print(f'  {label[:70]:70s}  {shown}')
        only = sorted(set(runs[base][0]) ^ set(runs[HERE][0]))
        if only:
            print(f'  ({len(only)} line(s) printed by one tree only, not compared)')
    return code


if __name__ == '__main__':
    sys.exit(main())
