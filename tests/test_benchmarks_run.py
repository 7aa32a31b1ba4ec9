"""
Every benchmark script still runs (tiny settings, own ROS domain); no timing is asserted.

Benchmarks measure speed and print figures; this only guards them against bit rot, e.g. a
removed import, so that ``make bench`` keeps working. The scripts run two at a time (the
machine's two cores; each process mostly starts up, imports and discovers), each on its own
domain, so the module costs about half of their summed time; each test waits for its own.
``bench_realtime.py`` runs alone: its loops run at SCHED_FIFO, which must not compete with
another benchmark for the two cores.
"""
from concurrent.futures import ThreadPoolExecutor
import os
from pathlib import Path
import subprocess
import sys

from conftest import check_domain_id, next_domain_id
import pytest

BENCH = Path(__file__).resolve().parents[1] / 'benchmarks'

CASES = {
    'bench_core.py': (['--repeats', '1', '--steps', '300'], {}, 'us/step'),
    'bench_lockstep.py': ([], {'BENCH_REPEATS': '1', 'BENCH_DURATION': '0.05'}, 'best:'),
    'bench_latency.py': ([], {'BENCH_REPEATS': '1', 'BENCH_SAMPLES': '20'}, 'controller/echo'),
    # every loop with the options on (off only leaves them out), all in one child process
    # (BENCH_FRESH=0): about 8 s, not 30
    'bench_realtime.py': ([], {'BENCH_REPEATS': '1', 'BENCH_SECONDS': '0.1', 'BENCH_FRESH': '0',
                               'BENCH_OPTIONS': 'on'},
                          'target (12 actuators, 2 processes) p99 latency'),
    'bench_recorder.py': (['--seconds', '1', '--repeats', '1', '--messages', '2000'], {},
                          'file size:'),
    'bench_analyze.py': (['--configurations', '12', '--baseline', '2', '--jobs', '2'], {},
                         'per configuration'),
    'bench_identify.py': (['--repeats', '1', '--seconds', '4'], {}, 'scipy.signal.dlsim'),
    'bench_multi_offline.py': (['--repeats', '1', '--duration', '0.05', '--sizes', '1', '3'], {},
                               'K x single s'),
}
# bench_recorder exits 1 when its loss target (0 lost) is missed; in a 1 s run a best-effort
# sample or two can go before discovery settles, so only a crash fails the smoke test there.
ALLOWED_CODES = {'bench_recorder.py': (0, 1)}


def test_every_benchmark_is_covered():
    assert {p.name for p in BENCH.glob('bench_*.py')} == set(CASES)


def _run(script, domain_id):
    args, extra, _ = CASES[script]
    env = dict(os.environ, ROS_DOMAIN_ID=str(check_domain_id(domain_id)), PYTHONUNBUFFERED='1',
               BENCH_DOMAIN=str(domain_id), SEA_BENCH_DOMAIN=str(domain_id), **extra)
    env.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
    return subprocess.run([sys.executable, str(BENCH / script), *args], capture_output=True,
                          text=True, timeout=300, env=env, cwd=str(BENCH.parent))


ALONE = ('bench_realtime.py',)


@pytest.fixture(scope='module')
def started():
    """Start the benchmarks, two at a time; ``{script: future of its CompletedProcess}``."""
    with ThreadPoolExecutor(max_workers=2) as pool:
        yield {script: pool.submit(_run, script, next_domain_id())
               for script in sorted(CASES) if script not in ALONE}


@pytest.mark.parametrize('script', sorted(CASES))
def test_benchmark_runs(script, started, domain_id):
    if script in ALONE:
        for others in started.values():
            others.exception()           # wait until the others are done
        done = _run(script, domain_id)
    else:
        done = started[script].result()
    expected = CASES[script][2]
    assert done.returncode in ALLOWED_CODES.get(script, (0,)), \
        done.stdout[-3000:] + done.stderr[-3000:]
    assert 'Traceback' not in done.stderr, done.stderr[-3000:]
    assert expected in done.stdout, done.stdout[-3000:]
