"""Two rows of issue 27 over a sweep of valve dynamics (docs/model.md "Valve dynamics",
docs/closed-loop.md "The published designs on our model"):

- ``tables``: Tables 6.1/6.2's identified families (`hydrosize.thesis_rig.identified_family`, the issue's
  bar) with both POCVs, or both CBVs' main poppets, second order at 50/100/300 Hz, damping 0.7/2 (and
  POCV pilot lags of 0 and 10 ms); one line per setting: how many of the 12 fits leave the ranges.
- ``closed-loop``: the published C2/F2 and C1/F1 (`configs/cbv_closed_loop.yaml`,
  `configs/pocv_closed_loop.yaml`) at 41 and 245 kg, +/-0.03 m/s, over the same settings (POCV lags
  0, 10, 30 ms); one line per setting: each run's time on the command limit and envelope violation.

With ``--pocv-hysteresis H`` (configuration 1) and ``--cbv-hysteresis H`` (configuration 2) the
moving poppets reseat H Pa below their cracking pressure.

Run: .venv/bin/python benchmarks/dynamics_rows.py tables|closed-loop [--pocv-hysteresis 3e4] [--cbv-hysteresis 2e6]
     (a few minutes each on 2 cores)
"""
import argparse
import itertools
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize import thesis_rig as rig  # noqa: E402
from hydrosize.closedloop import run_closed_loop  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402
from hydrosize.specs.params import with_values  # noqa: E402

FREQUENCIES_HZ = (50.0, 100.0, 300.0)
DAMPING_RATIOS = (0.7, 2.0)


def dynamics(valves, frequency_hz, damping_ratio, pilot_lag_s, hysteresis_pa=0.0) -> dict:
    """Dotted overrides making ``valves`` second order, all alike."""
    return {f"circuit.{valve}.dynamics": {"model": "second_order", "natural_frequency_hz": frequency_hz,
                                          "damping_ratio": damping_ratio, "pilot_time_constant_s": pilot_lag_s,
                                          "hysteresis_pa": hysteresis_pa}
            for valve in valves}


def settings(configuration, lags_s, hysteresis=0.0):
    valves = ("pocv_a", "pocv_b") if configuration == 1 else ("cbv_a", "cbv_b")
    lags = lags_s if configuration == 1 else (0.0,)      # a lagged CBV pilot limit-cycles
    return [(f, z, lag, dynamics(valves, f, z, lag, hysteresis))
            for f, z, lag in itertools.product(FREQUENCIES_HZ, DAMPING_RATIOS, lags)]


def tables(hysteresis_pa):
    for configuration in (1, 2):
        hysteresis = hysteresis_pa[configuration]
        for f, z, lag, values in settings(configuration, (0.0, 0.01), hysteresis):
            found = rig.identified_family(configuration, overrides=values)
            outside = found.values["outside"]
            print(f"configuration {configuration}, {f:g} Hz, zeta {z:g}, pilot lag {lag * 1e3:g} ms, "
                  f"hysteresis {hysteresis / 1e6:g} MPa: "
                  f"{len(outside)} of 12 outside ({', '.join(outside) or '-'}); poles above 8.5 rad/s: "
                  f"{found.values['too_fast'] or '-'}", flush=True)


def closed_loop(hysteresis_pa):
    for configuration, name in ((2, "cbv_closed_loop"), (1, "pocv_closed_loop")):
        hysteresis = hysteresis_pa[configuration]
        spec = load_case(ROOT / "configs" / f"{name}.yaml").spec
        for f, z, lag, values in settings(configuration, (0.0, 0.01, 0.03), hysteresis):
            case = with_values(spec, {**values, "closed_loop.loads_kg": [41, 245],
                                      "closed_loop.references_m_s": [0.03, -0.03]})
            runs = run_closed_loop(case, workers=2).runs
            print(f"{name}, {f:g} Hz, zeta {z:g}, pilot lag {lag * 1e3:g} ms, hysteresis {hysteresis / 1e6:g} MPa: "
                  "saturated "
                  + ", ".join(f"{r.metrics['saturation_time_s']:.2f}" for r in runs) + " s; envelope violation "
                  + ", ".join(f"{r.metrics['envelope_violation_m_s'] * 1e3:.0f}" for r in runs) + " mm/s", flush=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("row", choices=("tables", "closed-loop"))
    parser.add_argument("--pocv-hysteresis", type=float, default=0.0,
                        help="configuration 1's POCVs' hysteresis, Pa (default 0: none)")
    parser.add_argument("--cbv-hysteresis", type=float, default=0.0,
                        help="configuration 2's CBVs' hysteresis, Pa (default 0: none)")
    args = parser.parse_args()
    hysteresis_pa = {1: args.pocv_hysteresis, 2: args.cbv_hysteresis}
    tables(hysteresis_pa) if args.row == "tables" else closed_loop(hysteresis_pa)


if __name__ == "__main__":
    main()
