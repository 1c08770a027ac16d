"""Speed of `qft-design`: exact bound computation for 10 design frequencies x
360 phases x a 1000-plant template (robust stability and a sensitivity bound;
and the exact pairwise tracking bound on a 64-plant template), and the
automatic design of each thesis family (search with its cutting-plane
rounds, and the whole run with prefilter, analysis and sampled analysis; best
of two after a warm-up), on the default workers, with the noise-band gain of the controller that runs
(the search's cost) and the classic high-frequency gain beside it.
With ``--seeds N``: each automatic design (shipped, sampled at 1 kHz, and the
same without ``discretise``) from N seeds, with the spread of the noise-band
gains and whether every one is certified (the worst case over the whole box).

Run: .venv/bin/python benchmarks/bench_qft.py [--seeds 10]
Results go in docs/benchmarks.md and docs/qft.md.
"""
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.qft import design_qft  # noqa: E402
from hydrosize.qft.bounds import compute_bounds  # noqa: E402
from hydrosize.qft.family import family_from_list  # noqa: E402
from hydrosize.qft.requirements import Requirement, Tracking, Weight  # noqa: E402
from hydrosize.qft.templates import compute_template  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402


def best_of(n, func):
    times = []
    for _ in range(n):
        start = time.perf_counter()
        func()
        times.append(time.perf_counter() - start)
    return min(times)


def bounds_benchmark():
    rng = np.random.default_rng(0)
    k, a, b = rng.uniform(1, 10, 1000), rng.uniform(1, 5, 1000), rng.uniform(20, 30, 1000)
    k[0], a[0], b[0] = 1, 1, 30
    family = family_from_list([[x] for x in k], [np.polymul([1, ai], [1, bi]) for ai, bi in zip(a, b)])
    template = compute_template(family, np.geomspace(0.1, 100, 10))
    specs = [Requirement("robust_stability", Weight(1.2)), Requirement("sensitivity", Weight(2.0))]
    phases = np.arange(-359.0, 1.0)
    seconds = best_of(3, lambda: compute_bounds(template, specs, phase_deg=phases))
    small = compute_template(family.take(np.arange(64)), np.geomspace(0.1, 100, 10))
    tracking = Tracking((1.0,), (0.25, 1.0), (1.0,), (0.01, 0.16, 1.0), 0.1, 100.0)
    tracking_s = best_of(3, lambda: compute_bounds(small, specs, tracking, phase_deg=phases))
    return seconds, tracking_s


def seeds_benchmark(count: int):
    """Ten (``count``) seeds of each automatic design: gain, verdict, wall time."""
    import yaml

    from hydrosize.specs import CaseSpec

    print("| design | seeds | noise-band gain (dB): best, worst, spread | all certified and met | wall (s): median, max |")
    print("|---|---|---|---|---|")
    for name in ("qft_table61_auto", "qft_table62_auto"):
        for sampled in (True, False):
            data = yaml.safe_load((ROOT / "configs" / f"{name}.yaml").read_text())
            if not sampled:
                data["qft"].pop("discretise")
            gains, met, walls = [], [], []
            for seed in range(count):
                data["qft"]["controller"]["seed"] = seed
                start = time.perf_counter()
                result = design_qft(CaseSpec.model_validate(data))
                walls.append(time.perf_counter() - start)
                gains.append(result.noise_band.gain_db)
                met.append(result.all_specs_met and result.analysis.over_box and result.search.converged)
            label = f"{name} ({'sampled 1 kHz' if sampled else 'continuous'})"
            print(f"| {label} | {count} | {min(gains):.2f}, {max(gains):.2f}, {max(gains) - min(gains):.2f} | "
                  f"{sum(met)}/{count} | {np.median(walls):.1f}, {max(walls):.1f} |", flush=True)


def main():
    if "--seeds" in sys.argv:
        print(f"machine: {platform.machine()}, {os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f}")
        seeds_benchmark(int(sys.argv[sys.argv.index("--seeds") + 1]))
        return
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
          f"numpy {np.__version__}; load average {os.getloadavg()[0]:.1f}")
    # Warm caches (numba's compiled kernels, imports): a given design and an automatic one.
    design_qft(load_case(ROOT / "configs" / "qft_table62_published.yaml"))
    design_qft(load_case(ROOT / "configs" / "qft_benchmark_parametric.yaml"))
    seconds, tracking_s = bounds_benchmark()
    print(f"bounds, 10 frequencies x 360 phases x 1000 plants (|T| <= 1.2, |S| <= 2): {seconds:.3f} s (target < 2 s)")
    print(f"bounds with the exact pairwise tracking bound, 64-plant template: {tracking_s:.3f} s")
    print("| family | search (s) | rounds | whole run (s) | noise-band gain (dB) | HF gain (dB) | crossover (rad/s) | all specs met |")
    for name in ("qft_table61_auto", "qft_table62_auto"):
        case = load_case(ROOT / "configs" / f"{name}.yaml")
        whole = np.inf
        for _ in range(2):  # best of two
            start = time.perf_counter()
            result = design_qft(case)
            whole = min(whole, time.perf_counter() - start)
        m = result.analysis.metrics
        print(f"| {name} | {result.search.wall_time_s:.1f} | {result.search.rounds} | {whole:.1f} | "
              f"{result.noise_band.gain_db:.1f} | {m.hf_gain_db:.1f} | {m.crossover_rad_s:.3g} | "
              f"{result.all_specs_met} |")
        print(f"   C = {result.controller.describe()}; F = {result.prefilter.describe()}; "
              f"sampling breaks: {', '.join(result.sampled.broken) or 'nothing'}")


if __name__ == "__main__":
    main()
