"""Wall time and simulator runs of calibrate on the synthetic rig of
tests/test_calibrate.py (three records: chirps at 0 and 245 kg and a multistep,
200 Hz, four noisy channels; five parameters, pump lag, tied line volumes,
leakage, viscous friction, bulk modulus), and a Monte Carlo over noise seeds of
how often the 95 % intervals hold the hidden values (five parameters, and the
two-parameter fit of pump lag and viscous friction with the other three at
their hidden values, a well-posed fit).

Run: .venv/bin/python benchmarks/bench_calibrate.py [--workers N] [--seeds N]
Results go in docs/benchmarks.md ("calibrate").
"""
import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from hydrosize.calibrate import calibrate  # noqa: E402
from hydrosize.specs.circuit import circuit_with_values  # noqa: E402
from test_calibrate import FIVE, HIDDEN, HIDDEN_VALUES, NOISE, _case, _write_records  # noqa: E402

TARGET_S = 300.0
TWO = {"pump.time_constant_s": FIVE["pump.time_constant_s"],
       "friction.viscous_n_s_per_m": FIVE["friction.viscous_n_s_per_m"]}


def _covered(result) -> list:
    return [bool(result.interval_low[k] <= HIDDEN_VALUES[name] <= result.interval_high[k])
            for k, name in enumerate(result.names)]


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--seeds", type=int, default=8, help="noise seeds of the Monte Carlo")
    parser.add_argument("--max-nfev", type=int, default=60, help="residual evaluations per start")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        paths = _write_records(Path(folder), HIDDEN, NOISE, seed=1)
        started = time.perf_counter()
        result = calibrate(_case(paths, FIVE, max_nfev=args.max_nfev, workers=args.workers))
        wall = time.perf_counter() - started
        print(f"five parameters, three records, {args.workers} workers: {wall:.1f} s, {result.nfev} evaluations, "
              f"{result.simulations} simulations; target {TARGET_S:.0f} s: {'met' if wall < TARGET_S else 'missed'}")
        print("\n".join(result.summary()))
        for label, parameters in (("five", FIVE), ("two", TWO)):
            covered, errors = [], []
            for seed in range(args.seeds):
                paths = _write_records(Path(folder), HIDDEN, NOISE, seed=100 + seed)
                case = _case(paths, parameters, max_nfev=args.max_nfev, workers=args.workers)
                others = {n: v for n, v in HIDDEN_VALUES.items() if n not in parameters}
                if "lines.volume_a_m3" in others:
                    others["lines.volume_b_m3"] = others["lines.volume_a_m3"]
                fit = calibrate(case.model_copy(update={"circuit": circuit_with_values(case.circuit, others)}))
                covered.append(_covered(fit))
                errors.append([fit.estimate[k] / HIDDEN_VALUES[n] - 1 for k, n in enumerate(fit.names)])
            rate = np.mean(covered, axis=0)
            worst = np.max(np.abs(errors), axis=0)
            print(f"Monte Carlo, {label} parameters, {args.seeds} seeds: coverage of the 95 % intervals "
                  + ", ".join(f"{n} {r:.0%} (worst error {w:.1%})" for n, r, w in zip(fit.names, rate, worst)))


if __name__ == "__main__":
    main()
