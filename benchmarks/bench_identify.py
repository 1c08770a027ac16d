"""Wall time of the full default identification (13 chirp cases of 70 s:
simulation, composite H1, fit, time-domain check) of each shipped high-load
configuration, and the family it gives beside Tables 6.1/6.2.

Run: .venv/bin/python benchmarks/bench_identify.py [--workers N]
Results go in docs/benchmarks.md ("identify") and docs/identify.md.
"""
import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

from hydrosize.executors import available_cores  # noqa: E402
from hydrosize.identify import identify_plants  # noqa: E402
from hydrosize.simulation import simulate  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402

CASES = {"pocv_high_load": "configuration_1", "cbv_high_load": "configuration_2"}
TARGET_S = 60.0


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--workers", type=int, default=-1, help="worker processes (-1: every core)")
    args = parser.parse_args()
    tables = yaml.safe_load((ROOT / "tests" / "data" / "thesis-tables.yaml").read_text())
    tables = tables["identified_family"]
    print(f"cores available: {available_cores()}, workers: {args.workers}, load average: "
          f"{', '.join(f'{x:.1f}' for x in os.getloadavg())}")
    for name, table in CASES.items():
        case = load_case(ROOT / "configs" / f"{name}.yaml")
        simulate(case)  # warm the numba cache outside the timing
        started = time.perf_counter()
        result = identify_plants(case, workers=args.workers)
        wall = time.perf_counter() - started
        flagged = [c.name for c in result.cases if c.flags]
        costs = [c.fit.cost for c in result.cases if c.fit is not None]
        tics = [c.check.tic for c in result.cases if c.check is not None]
        print(f"\n{name}: {len(result.cases)} cases in {wall:.1f} s "
              f"({'meets' if wall < TARGET_S else 'misses'} the {TARGET_S:.0f} s target); "
              f"J {min(costs):.3g}-{max(costs):.3g}, TIC {min(tics):.3f}-{max(tics):.3f}; "
              f"flagged: {', '.join(flagged) or 'none'}")
        print("| coefficient | ours | thesis |\n|---|---|---|")
        thesis = {k: v for k, v in tables[table].items()}
        for coefficient, (low, high) in result.family.ranges.items():
            ref = thesis.get(coefficient)
            ref_text = f"{ref[0]:.5g} - {ref[1]:.5g}" if ref else "-"
            print(f"| {coefficient} | {low:.5g} - {high:.5g} | {ref_text} |")
        for c in result.cases:
            if c.fit is not None:
                band = (c.frf.omega_rad_s >= 0.37) & (c.frf.omega_rad_s <= 7.5)
                print(f"  {c.name:22s} J {c.fit.cost:7.3g} TIC {c.check.tic:.3f} "
                      f"min coherence {c.frf.coherence[band].min():.3f} "
                      + " ".join(f"{n}={v:.4g}{'*' if bad else ''}"
                                 for n, v, bad in zip(c.fit.names, c.fit.values, c.fit.insensitive)))


if __name__ == "__main__":
    main()
