"""Wall time and simulator runs of calibrate on the synthetic rigs of
tests/test_calibrate.py (per configuration three records: chirps at 0 and
245 kg and a multistep, 200 Hz, four noisy channels; five parameters: pump lag,
tied line volumes, leakage, viscous friction, bulk modulus; started from the
shipped defaults), and a Monte Carlo over noise seeds of how often each
unflagged parameter lies within 10 % and inside its own 95 % interval.

Run: .venv/bin/python benchmarks/bench_calibrate.py [--workers N] [--seeds N] [--configurations 1 2]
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

from hydrosize.calibrate import calibrate_model  # noqa: E402
from test_calibrate import FIT, FIVE, HIDDEN, HIDDEN_VALUES, NOISE, _case, _write_records  # noqa: E402

TARGET_S = 300.0


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--seeds", type=int, default=8, help="noise seeds of the Monte Carlo")
    parser.add_argument("--configurations", type=int, nargs="+", default=[1, 2])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        for configuration in args.configurations:
            rows = []
            for seed in range(1, args.seeds + 1):
                paths = _write_records(Path(folder), HIDDEN, NOISE, seed=seed, configuration=configuration)
                started = time.perf_counter()
                fit = calibrate_model(_case(paths, FIVE, configuration=configuration, **{**FIT, "workers": args.workers}))
                wall = time.perf_counter() - started
                error = np.array([fit.estimate[k] / HIDDEN_VALUES[n] - 1 for k, n in enumerate(fit.names)])
                covered = np.array([fit.interval_low[k] <= HIDDEN_VALUES[n] <= fit.interval_high[k]
                                    for k, n in enumerate(fit.names)])
                flagged = np.array([bool(f) for f in fit.flags])
                rows.append((wall, fit.nfev, fit.simulations, fit.s2, error, covered, flagged))
                print(f"configuration {configuration} seed {seed}: {wall:.1f} s, {fit.nfev} evaluations, "
                      f"{fit.simulations} simulations, s2 {fit.s2:.3f}; "
                      + ", ".join(f"{n} {e:+.2%}{' in' if c else ' OUT'}{' flagged' if f else ''}"
                                  for n, e, c, f in zip(fit.names, error, covered, flagged)), flush=True)
            walls = [r[0] for r in rows]
            print(f"configuration {configuration}: wall {np.median(walls):.1f} s median, {max(walls):.1f} s worst "
                  f"(target {TARGET_S:.0f} s), {np.median([r[2] for r in rows]):.0f} simulations median")
            for k, name in enumerate(fit.names):
                unflagged = [r for r in rows if not r[6][k]]
                covered = np.mean([r[5][k] for r in unflagged]) if unflagged else float("nan")
                within = np.mean([abs(r[4][k]) < 0.10 for r in unflagged]) if unflagged else float("nan")
                print(f"  {name}: flagged {len(rows) - len(unflagged)}/{len(rows)}; unflagged: inside its 95 % "
                      f"interval {covered:.0%}, within 10 % {within:.0%}, worst error "
                      f"{max((abs(r[4][k]) for r in unflagged), default=float('nan')):.2%}")


if __name__ == "__main__":
    main()
