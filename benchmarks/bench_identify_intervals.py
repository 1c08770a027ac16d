"""Do identify's 95 % coefficient intervals cover the true values 95 % of the time?

Monte Carlo over noise seeds (issue 16): a known plant, simulated linearly under
the thesis's chirp (70 s, 2.68 V, the model's 1 kHz output rate), plus white
output noise of a given fraction of rms(y); each record is identified as the
stage does (:func:`hydrosize.identify.fit.identify_response`: composite-window
H1, the 1/2 fit, the chain's bias at the fit, the time-domain residual as the
noise). For each plant,
noise level and coefficient: how often the interval holds the true value, the
mean reported standard error against the spread of the estimates over the
seeds, and how often the coefficient is flagged.

Run: .venv/bin/python benchmarks/bench_identify_intervals.py [--seeds 100] [--noise 0.02 0.05 0.2] [--plants ...]
Results go in docs/identify.md ("Coefficient intervals").
"""
import argparse
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from scipy import signal as sps

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.identify.fit import identify_response  # noqa: E402
from hydrosize.identify.frf import log_grid  # noqa: E402
from hydrosize.sim.signals import chirp  # noqa: E402
from hydrosize.specs import IdentifyChirp  # noqa: E402

T_S = np.arange(0, 70.0 + 1e-9, 1e-3)
U_V = chirp(T_S, IdentifyChirp(amplitude_v=2.68))
OMEGA = log_grid(0.376, 18.85, 100)
# name: (b1, b0, a1, a0). The first is determined by the band (zero and poles inside it);
# the second is Table 6.1's low corner (zero at 0.0125 rad/s, a pole at 0.105 rad/s): b0 and a0
# are barely seen by a 0.37-7.5 rad/s chirp.
PLANTS = {
    "poles and zero in the band": (0.10, 0.20, 3.0, 4.0),
    "Table 6.1 low corner": (0.00937, 0.000117, 3.55, 0.362),
}


def one(args):
    coefficients, noise, seed = args
    b1, b0, a1, a0 = coefficients
    _, y, _ = sps.lsim(([b1, b0], [1, a1, a0]), U_V, T_S)
    rng = np.random.default_rng(seed)
    y = y + noise * np.sqrt(np.mean(y ** 2)) * rng.standard_normal(y.size)
    _, fit, _ = identify_response(T_S, U_V, y, OMEGA)
    return fit.values, fit.standard_error, fit.insensitive


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=100)
    parser.add_argument("--noise", type=float, nargs="+", default=[0.02, 0.05, 0.2])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--plants", nargs="+", choices=list(PLANTS), default=list(PLANTS))
    args = parser.parse_args()
    started = time.perf_counter()
    print("| plant | noise | coefficient | true | coverage of the 95 % interval | mean standard error "
          "| spread over seeds | flagged |")
    print("|---|---|---|---|---|---|---|---|")
    with ProcessPoolExecutor(args.workers) as pool:
        for name in args.plants:
            coefficients = PLANTS[name]
            for level, noise in enumerate(args.noise):
                # Other seeds at each level: the same draws scaled would repeat one experiment.
                out = list(pool.map(one, [(coefficients, noise, 1000 * level + seed) for seed in range(args.seeds)]))
                values = np.array([o[0] for o in out])
                errors = np.array([o[1] for o in out])
                flagged = np.array([o[2] for o in out])
                covered = np.abs(values - np.array(coefficients)) <= 1.959964 * errors
                for k, label in enumerate(("b1", "b0", "a1", "a0")):
                    print(f"| {name} | {100 * noise:g} % | {label} | {coefficients[k]:.4g} | "
                          f"{100 * covered[:, k].mean():.0f} % | {errors[:, k].mean():.3g} | "
                          f"{values[:, k].std(ddof=1):.3g} | {100 * flagged[:, k].mean():.0f} % |", flush=True)
    print(f"\n{args.seeds} seeds; {time.perf_counter() - started:.0f} s")


if __name__ == "__main__":
    main()
