"""Wall time and simulator runs of calibrate on the synthetic rigs of
tests/test_calibrate.py (per configuration three records: chirps at 0 and
245 kg and a multistep whose retraction limit-cycles, 200 Hz, four noisy
channels; five parameters: pump lag, tied line volumes, leakage, viscous
friction, bulk modulus; the section's defaults from the first guesses, no
window named), and a Monte Carlo over noise seeds of how often each unflagged
parameter lies within 10 % and inside its own 95 % interval.

Run: .venv/bin/python benchmarks/bench_calibrate.py [--workers N] [--seeds N] [--configurations 1 2]
     [--named-windows]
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
from test_calibrate import FIT, FIVE, HIDDEN, HIDDEN_VALUES, LIMIT_CYCLE_S, NOISE, _case, _write_records  # noqa: E402

TARGET_S = 180.0


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=2, help="worker processes")
    parser.add_argument("--seeds", type=int, default=20, help="noise seeds of the Monte Carlo")
    parser.add_argument("--configurations", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--named-windows", action="store_true",
                        help="name the multistep's limit cycle in exclude_s (as before the fit found it)")
    args = parser.parse_args()
    pooled = []
    with tempfile.TemporaryDirectory() as folder:
        for configuration in args.configurations:
            rows = []
            exclude = LIMIT_CYCLE_S[configuration] if args.named_windows else None
            for seed in range(1, args.seeds + 1):
                paths = _write_records(Path(folder), HIDDEN, NOISE, seed=seed, configuration=configuration)
                case = _case(paths, FIVE, configuration=configuration, exclude=exclude,
                             **{**FIT, "workers": args.workers})
                started = time.perf_counter()
                fit = calibrate_model(case)
                wall = time.perf_counter() - started
                error = np.array([fit.estimate[k] / HIDDEN_VALUES[n] - 1 for k, n in enumerate(fit.names)])
                covered = np.array([fit.interval_low[k] <= HIDDEN_VALUES[n] <= fit.interval_high[k]
                                    for k, n in enumerate(fit.names)])
                flagged = np.array([bool(f) for f in fit.flags])
                windows = [fit.records[i].record.windows_s for i in range(len(fit.records))]
                rows.append((wall, fit.nfev, fit.simulations, fit.s2, error, covered, flagged, fit.model_adequate,
                             np.array(fit.robust_ratio), fit.interval_method))
                print(f"configuration {configuration} seed {seed}: {wall:.1f} s, {fit.nfev} evaluations, "
                      f"{fit.simulations} simulations, s2 {fit.s2:.3f}, adequate {fit.model_adequate}, windows "
                      f"{[[tuple(round(e, 2) for e in w) for w in ws] for ws in windows]}; "
                      + ", ".join(f"{n} {e:+.2%}{' in' if c else ' OUT'}{' flagged' if f else ''} (x{r:.2f} {m})"
                                  for n, e, c, f, r, m in zip(fit.names, error, covered, flagged, fit.robust_ratio,
                                                              fit.interval_method)), flush=True)
            walls = [r[0] for r in rows]
            print(f"configuration {configuration}: wall {np.median(walls):.1f} s median, {max(walls):.1f} s worst "
                  f"(target {TARGET_S:.0f} s), {np.median([r[2] for r in rows]):.0f} simulations median; verdict "
                  f"passed {sum(r[7] for r in rows)}/{len(rows)}")
            for k, name in enumerate(fit.names):
                unflagged = [r for r in rows if not r[6][k]]
                covered = np.mean([r[5][k] for r in unflagged]) if unflagged else float("nan")
                within = np.mean([abs(r[4][k]) < 0.10 for r in unflagged]) if unflagged else float("nan")
                pooled += [r[5][k] for r in unflagged]
                print(f"  {name}: flagged {len(rows) - len(unflagged)}/{len(rows)}; unflagged: inside its 95 % "
                      f"interval {sum(r[5][k] for r in unflagged)}/{len(unflagged)} ({covered:.0%}), within 10 % "
                      f"{within:.0%}, worst error {max((abs(r[4][k]) for r in unflagged), default=float('nan')):.2%}, "
                      f"all within 10 % {sum(abs(r[4][k]) < 0.10 for r in rows)}/{len(rows)}; robust ratio median "
                      f"{np.median([r[8][k] for r in rows]):.2f}, profile on {sum(r[9][k] == 'profile' for r in rows)}")
    print(f"pooled coverage of the unflagged 95 % intervals: {sum(pooled)}/{len(pooled)} "
          f"({np.mean(pooled):.1%})")


if __name__ == "__main__":
    main()
