"""Wall time of the full pipeline on configs/demo.yaml (forced rerun), and of
a 5-load closed-loop sweep with 1 and 2 local workers (the speed-up).

Run: .venv/bin/python benchmarks/bench_sweep.py
Results go in docs/benchmarks.md.
"""
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hydrosize.executors import make_executor  # noqa: E402
from hydrosize.pipeline import run_pipeline  # noqa: E402
from hydrosize.specs import load_case  # noqa: E402
from hydrosize.sweep import SweepAxis, run_sweep  # noqa: E402


def main():
    case = load_case(ROOT / "configs" / "demo.yaml")
    started = time.perf_counter()
    run_pipeline(case, force=True)
    pipeline_s = time.perf_counter() - started
    print(f"pipeline (4 stages, forced): {pipeline_s:.1f} s", flush=True)
    qft = (case.output_dir() / "qft.h5").resolve()
    with tempfile.TemporaryDirectory() as folder:
        spec = Path(folder) / "sweep.yaml"
        spec.write_text(f"""
circuit: {{configuration: 2}}
closed_loop:
  qft_artefact: {qft}
  references_m_s: [0.03, -0.03, 0.045, -0.045]
  duration_s: 20
  workers: 1
""")
        swept = load_case(spec)
        axes = [SweepAxis.parse("closed_loop.loads_kg=[0],[41],[122],[245],[368]")]
        walls = {}
        for workers in (1, 2):
            executor = make_executor(workers)
            started = time.perf_counter()
            result = run_sweep(swept, axes, "closed-loop", Path(folder) / f"w{workers}", executor)
            executor.close()
            walls[workers] = time.perf_counter() - started
            print(f"closed-loop sweep, 5 loads x 4 steps of 20 s, {workers} worker(s): {walls[workers]:.1f} s "
                  f"({len(result.failed)} failed)", flush=True)
    print(f"speed-up 1 -> 2 workers: {walls[1] / walls[2]:.2f}x")


if __name__ == "__main__":
    main()
