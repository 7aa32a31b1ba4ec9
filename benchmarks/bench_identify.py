"""
Benchmark: wall time of one identification (issue 10) against a bare ``scipy.signal.dlsim``.

The data is the issue's case: 20 s at 1 kHz of a Schroeder multisine (0.5-100 Hz, 0.05 N m
peak) sent in open loop to a plant unlike Table 1 (``config/scenarios/identify_open_loop.yaml``),
1.14 deg noise on both angles, simulated once. Measured in the same run: ``core.identify
.identify`` on it (equation-error start, output-error fit, reweighting, statistics) and one
``scipy.signal.dlsim`` of the same ZOH model and length (what one model evaluation of a naive
fit would cost). Target (issue 10): the identification <= 10 s.

Run: ``.venv/bin/python benchmarks/bench_identify.py [--repeats 3] [--seconds 20]``.
Prints medians of repeats and the fit's largest relative error.
"""
import argparse
from pathlib import Path
import statistics
import sys
import time

import numpy as np
from scipy import signal

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sea_adrc_ros.core.design import zoh  # noqa
from sea_adrc_ros.core.identify import identify, IdentificationData  # noqa
from sea_adrc_ros.core.model import state_space  # noqa
from sea_adrc_ros.core.plant import SeaPlant  # noqa
from sea_adrc_ros.core.profiles import profile_from_spec  # noqa
from sea_adrc_ros.core.scenario import load_scenario  # noqa


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--repeats', type=int, default=3)
    parser.add_argument('--seconds', type=float, default=20.0)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / 'config' / 'scenarios' / 'identify_open_loop.yaml')
    truth, dt = scenario.plant, 1.0 / scenario.rate
    steps = int(round(args.seconds * scenario.rate))
    torque = profile_from_spec(scenario.setpoint).sample(np.arange(steps) * dt)
    plant = SeaPlant(truth, dt, noise_std_deg=(1.14, 1.14), seed=1)
    angles = np.empty((steps, 2))
    for k in range(steps):
        angles[k] = plant.measure()
        plant.step(torque[k])
    data = IdentificationData(dt, torque, angles[:, 0], angles[:, 1], 'bench')
    m = state_space(truth)
    Phi, Gamma = zoh(m.A, m.B_u, dt)
    system = (Phi, Gamma, m.C, np.zeros((2, 1)), dt)

    dlsim_times, fit_times, fit = [], [], None
    for _ in range(args.repeats):
        start = time.perf_counter()
        signal.dlsim(system, torque)
        dlsim_times.append(time.perf_counter() - start)
        start = time.perf_counter()
        fit = identify([data])
        fit_times.append(time.perf_counter() - start)
    worst = max(abs(e) for e in fit.relative_errors(truth).values())
    dlsim_s, fit_s = statistics.median(dlsim_times), statistics.median(fit_times)
    print(f'{args.seconds:g} s at {scenario.rate:g} Hz ({steps} samples), median of '
          f'{args.repeats}:')
    print(f'  scipy.signal.dlsim, one simulation: {dlsim_s * 1e3:9.1f} ms')
    print(f'  identify (6 parameters):            {fit_s:9.2f} s  '
          f'= {fit_s / dlsim_s:.0f} dlsim runs; {fit.evaluations} model evaluations')
    print(f'  largest relative error: {100 * worst:.3f} %; target <= 10 s: '
          f'{"met" if fit_s <= 10.0 else "MISSED"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
