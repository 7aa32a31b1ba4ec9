"""
Benchmark: microseconds per controller step, the batched bank for K actuators, the runner.

Every variant's step is measured against a bare numpy matrix-vector product of the same size.
The bank (``core/bank.py``, issue 12) steps K controllers (a mix of variants, cycling through
every mode and variant) as one batched computation; its time is printed for K = 1, 3, 12, 48
against K single steps measured in the same run (target: K = 12 <= 3x one single step),
twice: with automatic garbage collection, and with the collector frozen and off as the nodes
run it (``gc_control``, their default), both sides alike.

Run: ``.venv/bin/python benchmarks/bench_core.py [--repeats 7] [--steps 20000]``.
Prints medians of repeats; the baseline is measured in the same run.
"""
import argparse
import gc
from pathlib import Path
import statistics
import sys
import time

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sea_adrc_ros.core.bank import ControllerBank  # noqa
from sea_adrc_ros.core.config import ControllerConfig  # noqa
from sea_adrc_ros.core.controllers import make_controller  # noqa
from sea_adrc_ros.core.runner import run_scenario  # noqa
from sea_adrc_ros.core.scenario import load_scenario  # noqa
from sea_adrc_ros.core.settings import VARIANTS  # noqa


def time_per_call(function, steps, repeats, gc_frozen=False):
    """
    Return the median over ``repeats`` of the time per call [us] of ``function(steps)``.

    ``gc_frozen``: as the nodes run with ``gc_control`` (their default): what exists is
    frozen and the collector is off while timing (it runs between repeats).
    """
    function(min(steps, 2000))  # warm-up
    samples = []
    for _ in range(repeats):
        if gc_frozen:
            gc.collect()
            gc.freeze()
            gc.disable()
        try:
            start = time.perf_counter()
            function(steps)
            samples.append((time.perf_counter() - start) / steps * 1e6)
        finally:
            if gc_frozen:
                gc.enable()
                gc.unfreeze()
    return statistics.median(samples)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--repeats', type=int, default=7)
    parser.add_argument('--steps', type=int, default=20000)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    inputs = [((float(a), float(b)), float(c)) for a, b, c in rng.normal(0, 0.1, (1000, 3))]
    print(f'{"controller":<22}{"states":>7}{"us/step":>10}{"baseline us":>13}{"ratio":>8}')
    for mode, variants in VARIANTS.items():
        for variant in variants:
            controller = make_controller(ControllerConfig.default(mode, variant=variant))
            n = controller._W.shape[0]
            W = np.ascontiguousarray(rng.normal(size=controller._W.shape))
            v = rng.normal(size=controller._W.shape[1])

            def run_controller(steps, c=controller):
                step = c.step
                for i in range(steps):
                    y, r = inputs[i % 1000]
                    step(y, r)

            def run_baseline(steps, W=W, v=v):
                for _ in range(steps):
                    W @ v

            us = time_per_call(run_controller, args.steps, args.repeats)
            base = time_per_call(run_baseline, args.steps, args.repeats)
            print(f'{mode + " " + variant:<22}{len(controller.state_names):>7}{us:>10.2f}'
                  f'{base:>13.2f}{us / base:>8.2f}   (W {n}x{controller._W.shape[1]})')
    print()
    mix = [(mode, variant) for mode, variants in VARIANTS.items() for variant in variants]
    single_controller = make_controller(ControllerConfig.default('force', variant='model_eso'))

    def run_single(steps, c=single_controller):
        step = c.step
        for i in range(steps):
            y, r = inputs[i % 1000]
            step(y, r)
    for gc_frozen in (False, True):
        single = time_per_call(run_single, args.steps, args.repeats, gc_frozen)
        collector = ('gc frozen, as with gc_control (the nodes default)' if gc_frozen
                     else 'automatic gc')
        print(f'{"bank of K":<14}{"us/step":>10}{"K single steps us":>19}{"vs 1 single":>13}'
              f'{"vs K singles":>14}   (single force model_eso step: {single:.2f} us; '
              f'{collector})')
        for k in (1, 3, 12, 48):
            controllers = [make_controller(ControllerConfig.default(
                *mix[i % len(mix)][:1], variant=mix[i % len(mix)][1])) for i in range(k)]
            bank = ControllerBank(controllers)
            ys = rng.normal(0, 0.1, (1000, k, 2))
            rs = rng.normal(0, 0.1, (1000, k))

            def run_bank(steps, bank=bank, ys=ys, rs=rs):
                step = bank.step
                for i in range(steps):
                    step(ys[i % 1000], rs[i % 1000])
            loose = [make_controller(ControllerConfig.default(
                *mix[i % len(mix)][:1], variant=mix[i % len(mix)][1])) for i in range(k)]

            def run_loose(steps, loose=loose):
                for i in range(steps):
                    y, r = inputs[i % 1000]
                    for c in loose:
                        c.step(y, r)
            steps = max(200, args.steps // k)
            us = time_per_call(run_bank, steps, args.repeats, gc_frozen)
            k_singles = time_per_call(run_loose, steps, args.repeats, gc_frozen)
            print(f'K = {k:<10}{us:>10.2f}{k_singles:>19.2f}{us / single:>12.2f}x'
                  f'{us / k_singles:>13.2f}x')
    print()
    print(f'{"offline runner":<32}{"steps":>8}{"wall s":>9}{"real-time factor":>18}')
    for name, variant in (('force_nominal', 'model_eso'), ('position_nominal', 'gpio')):
        scenario = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
        walls = [run_scenario(scenario, variant).wall_time for _ in range(3)]
        wall = statistics.median(walls)
        print(f'{name + " / " + variant:<32}{scenario.steps:>8}{wall:>9.3f}'
              f'{scenario.duration / wall:>17.1f}x')


if __name__ == '__main__':
    main()
