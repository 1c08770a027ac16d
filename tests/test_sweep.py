"""Sweeps: the grid, one artefact per point, the summary, failures that do
not stop the rest, and the same summary from local processes and Dask."""
import csv

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from conftest import sweep_locally_and_on_dask
from hydrosize.cli import app
from hydrosize.specs import load_case
from hydrosize.sweep import SweepAxis, grid

runner = CliRunner()

BASE = """
circuit: {configuration: 2}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.4}
solver: {output_rate_hz: 100, method: rk4}
metrics: {jerk_cutoff_hz: 20}
"""
LOADS = "load.attached_mass_kg=0,41,122,245,368"


def invoke(*args):
    result = runner.invoke(app, [str(a) for a in args])
    return result.exit_code, result.output + (result.stderr if result.stderr_bytes is not None else "")


@pytest.fixture
def base(tmp_path):
    path = tmp_path / "base.yaml"
    path.write_text(BASE)
    return load_case(path)


def _table(path):
    with open(path) as handle:
        return list(csv.DictReader(handle))


def test_axis_parsing_and_the_grid_is_the_product_of_the_axes(base):
    axes = [SweepAxis.parse(LOADS), SweepAxis.parse("signal.amplitude_v=1, -2.5")]
    assert axes[0].values == [0, 41, 122, 245, 368] and axes[1].values == [1, -2.5]
    points = grid(base.spec, axes, "base")
    assert len(points) == 10
    assert {(p.spec.load.attached_mass_kg, p.spec.signal.amplitude_v) for p in points} == {
        (m, a) for m in (0, 41, 122, 245, 368) for a in (1, -2.5)}
    assert points[0].spec.name == "base__attached_mass_kg-0__amplitude_v-1"


def test_the_same_summary_from_local_processes_and_a_dask_local_cluster(base, tmp_path):
    local, dask = sweep_locally_and_on_dask(base, [SweepAxis.parse(LOADS)], "simulate", tmp_path)
    rows_local, rows_dask = _table(local.summary_csv), _table(dask.summary_csv)
    assert len(rows_local) == 5 and all(row["status"] == "ok" for row in rows_local)
    for a, b in zip(rows_local, rows_dask):
        assert {k: v for k, v in a.items() if k != "wall_time_s"} == {k: v for k, v in b.items() if k != "wall_time_s"}
    # Each point's artefact is its own simulation, and the summary quotes it.
    assert len({row["rms_jerk_m_s3"] for row in rows_local}) == 5
    for row in rows_local:
        mass = row["load.attached_mass_kg"]
        with h5py.File(tmp_path / "local" / f"attached_mass_kg-{mass}" / "sim.h5") as f:
            assert f.attrs["kind"] == "simulation"
            assert f"attached_mass_kg: {float(mass)}" in f.attrs["spec_yaml"]
            assert f.attrs["rms_jerk"] == pytest.approx(float(row["rms_jerk_m_s3"]), rel=1e-12)


def test_a_failing_point_is_recorded_and_the_rest_complete(base, tmp_path):
    # A 5 ms step is far beyond the explicit integrator's stability limit on
    # configuration 2: that point diverges.
    code, text = invoke("sweep", base.path, "--over", "solver.step_s=2e-5,5e-3,1e-5", "--out", tmp_path / "s",
                        "--workers", "2", "--quiet", "--require", "rms_jerk_m_s3 < 1e9")
    assert code == 1, text
    assert "1 of 3 points failed" in text
    assert "require rms_jerk_m_s3 < 1e+09: not met by 1 of 3: step_s-0.005 (failed)" in text, text  # no value: unmet
    rows = _table(tmp_path / "s" / "summary.csv")
    assert [row["status"] for row in rows] == ["ok", "failed", "ok"]
    assert "diverged" in rows[1]["error"] or "not finite" in rows[1]["error"]
    assert not (tmp_path / "s" / "step_s-0.005").exists()
    with h5py.File(tmp_path / "s" / "summary.h5") as f:
        assert f.attrs["kind"] == "sweep_summary"
        assert list(f["status"].asstr()[()]) == ["ok", "failed", "ok"]
        assert np.isnan(f["metrics/rms_jerk_m_s3"][1])


@pytest.mark.parametrize("over, message", [
    ("load.mass_kg=0,41", "no field 'mass_kg' in load; fields there: attached_mass_kg"),
    ("load.attached_mass_kg", "expected section.field=value1,value2"),
    ("load.attached_mass_kg=0,-5", "sweep point attached_mass_kg--5: invalid spec"),
    ("description=a b,a_b", "have one name, 'description-a_b'"),   # one folder for two points
])
def test_bad_axes_fail_before_anything_runs(base, tmp_path, over, message):
    code, text = invoke("sweep", base.path, "--over", over, "--out", tmp_path / "s")
    assert code == 2 and message in text, text
    assert not (tmp_path / "s").exists()


def test_a_bad_stage_or_scheduler_is_refused(base, tmp_path):
    code, text = invoke("sweep", base.path, "--over", LOADS, "--stage", "qft", "--out", tmp_path / "s")
    assert code == 2 and "--stage 'qft'" in text
    code, text = invoke("sweep", base.path, "--over", LOADS, "--stage", "optimize", "--out", tmp_path / "s")
    assert code == 2 and "no optimize section" in text


def test_a_closed_loop_sweep_writes_each_points_artefact(tmp_path):
    spec = tmp_path / "cl.yaml"
    spec.write_text("circuit: {configuration: 2}\nclosed_loop:\n"
                    "  controller: {gain: 300, zeros_rad_s: [10], integrators: 1}\n"
                    "  references_m_s: [0.03]\n  duration_s: 1.0\n")
    code, text = invoke("sweep", spec, "--over", "closed_loop.loads_kg=[0],[0, 245]", "--stage", "closed-loop",
                        "--out", tmp_path / "s", "--workers", "1", "--quiet")
    assert code == 0, text
    rows = _table(tmp_path / "s" / "summary.csv")
    assert [int(row["runs"]) for row in rows] == [1, 2]
    with h5py.File(tmp_path / "s" / "loads_kg-_0__245_" / "closed_loop.h5") as f:
        assert f.attrs["kind"] == "closed_loop" and len(f["runs"]) == 2


def test_an_identify_sweep_over_the_pump_lag(tmp_path):
    spec = tmp_path / "id.yaml"
    spec.write_text("circuit: {configuration: 1}\nidentify:\n  loads_kg: [245]\n  amplitudes_v: [2.68]\n"
                    "  asymmetric: null\n  chirp: {duration_s: 30, omega_min_rad_s: 1.0}\n")
    code, text = invoke("sweep", spec, "--over", "circuit.pump.time_constant_s=0.02,0.05", "--stage", "identify",
                        "--out", tmp_path / "s", "--workers", "2", "--quiet")
    assert code == 0, text
    rows = _table(tmp_path / "s" / "summary.csv")
    assert [int(row["cases"]) for row in rows] == [1, 1]
    with h5py.File(tmp_path / "s" / "time_constant_s-0.05" / "identify.h5") as f:
        assert f.attrs["kind"] == "identification"


def test_an_unexpected_exception_in_one_point_is_that_points_failure_and_the_rest_complete(base, tmp_path,
                                                                                          monkeypatch):
    import hydrosize.simulation
    from hydrosize.sweep import run_sweep

    simulate = hydrosize.simulation.simulate

    def buggy(case, **options):
        if case.spec.load.attached_mass_kg == 41:
            raise ZeroDivisionError("a bug at 41 kg")
        return simulate(case, **options)

    monkeypatch.setattr(hydrosize.simulation, "simulate", buggy)
    result = run_sweep(base, [SweepAxis.parse("load.attached_mass_kg=0,41,122")], "simulate", tmp_path / "s")
    rows = _table(result.summary_csv)
    assert [row["status"] for row in rows] == ["ok", "failed", "ok"]
    assert rows[1]["error"].startswith("ZeroDivisionError: a bug at 41 kg at test_sweep.py:")
    assert "a bug in hydrosize" in rows[1]["error"] and rows[1]["load.attached_mass_kg"] == "41"
    assert (tmp_path / "s" / "attached_mass_kg-0" / "sim.h5").is_file()
    assert (tmp_path / "s" / "attached_mass_kg-122" / "sim.h5").is_file()


def test_a_metrics_unit_is_the_longest_unit_ending_of_its_name():
    from hydrosize.sweep import unit_of

    assert [unit_of(name) for name in ("crossover_rad_s", "worst_violation_mm_s", "rms_jerk_m_s3", "rms_velocity_m_s",
                                       "worst_settling_time_s", "hf_gain_db", "phase_margin_deg", "max_pressure_pa",
                                       "worst_overshoot_pct", "s2")] == [
        "rad/s", "mm/s", "m/s^3", "m/s", "s", "dB", "deg", "Pa", "%", "1"]


def test_require_gates_ci_naming_the_points_that_miss_it_and_refuses_a_bad_condition(base, tmp_path):
    over = ["--over", "load.attached_mass_kg=0,245", "--workers", "1", "--quiet"]
    code, text = invoke("sweep", base.path, *over, "--out", tmp_path / "s")
    assert code == 0, text
    jerk = {row["load.attached_mass_kg"]: float(row["rms_jerk_m_s3"]) for row in _table(tmp_path / "s" / "summary.csv")}
    between = sum(jerk.values()) / 2
    assert min(jerk.values()) < between < max(jerk.values())
    worse = max(jerk, key=jerk.get)
    code, text = invoke("sweep", base.path, *over, "--out", tmp_path / "gate", "--require", f"rms_jerk_m_s3 < {between}",
                        "--require", "load.attached_mass_kg <= 245")
    assert code == 1, text
    assert f"require rms_jerk_m_s3 < {between:g}: not met by 1 of 2: attached_mass_kg-{worse} " in text, text
    assert "require load.attached_mass_kg <= 245: met by every point" in text
    assert (tmp_path / "gate" / "summary.csv").is_file()          # the sweep is kept
    code, text = invoke("sweep", base.path, *over, "--out", tmp_path / "pass", "--require", f"rms_jerk_m_s3<={1e9}")
    assert code == 0 and "met by every point" in text, text
    code, text = invoke("sweep", base.path, *over, "--out", tmp_path / "bad", "--require", "rms_jerk_m_s3 < fast")
    assert code == 2 and "--require 'rms_jerk_m_s3 < fast': expected 'COLUMN OP NUMBER'" in text, text
    assert not (tmp_path / "bad").exists()                        # refused before anything ran
    code, text = invoke("sweep", base.path, *over, "--out", tmp_path / "name", "--require", "jerk < 1")
    assert code == 2 and "no column 'jerk' in the summary; columns:" in text and "rms_jerk_m_s3" in text, text


SLOW = """
circuit: {configuration: 2}
load: {attached_mass_kg: 245}
signal: {kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 1.0}
solver: {output_rate_hz: 100, method: rk4, step_s: 2.0e-6}
metrics: {jerk_cutoff_hz: 20}
"""
SLOW_LOADS = "load.attached_mass_kg=0,41,82,122,245,368"


def _sweep_command(spec, out, *extra):
    import sys

    return [sys.executable, "-m", "hydrosize", "sweep", str(spec), "--over", SLOW_LOADS, "--quiet", "--out", str(out),
            *extra]


def _stopped_after_the_second_point(command, out) -> tuple:
    """Run a sweep command, SIGTERM it once the second point's artefact is there: its exit code,
    stderr and the summary rows it kept."""
    import signal
    import subprocess
    import time

    running = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "attached_mass_kg-41" / "sim.h5").is_file() and time.monotonic() < deadline:
        time.sleep(0.02)
    running.send_signal(signal.SIGTERM)
    _, stderr = running.communicate(timeout=120)
    assert running.returncode == 128 + signal.SIGTERM, stderr
    kept = _table(out / "summary.csv")
    assert 2 <= len(kept) < 6 and all(row["status"] == "ok" for row in kept), kept
    return stderr, kept


def test_sigterm_keeps_the_finished_points_and_resume_runs_only_the_rest_to_the_uninterrupted_summary(tmp_path):
    import subprocess

    spec = tmp_path / "slow.yaml"
    spec.write_text(SLOW)   # each point about 0.4 s, so the signal lands inside the third
    code, text = invoke(*_sweep_command(spec, tmp_path / "whole", "--workers", "1")[3:])   # uninterrupted, here
    assert code == 0, text
    out = tmp_path / "cut"
    stderr, kept = _stopped_after_the_second_point(_sweep_command(spec, out, "--workers", "1"), out)
    assert f"interrupted by SIGTERM: {len(kept)} of 6 points finished" in stderr and "--resume" in stderr, stderr
    written = {row["point"]: (out / row["point"] / "sim.h5").stat().st_mtime_ns for row in kept}
    resumed = subprocess.run(_sweep_command(spec, out, "--workers", "1", "--resume"), capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert all((out / point / "sim.h5").stat().st_mtime_ns == mtime for point, mtime in written.items())  # not rerun
    strip = lambda rows: [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]  # noqa: E731
    assert strip(_table(out / "summary.csv")) == strip(_table(tmp_path / "whole" / "summary.csv"))


def test_six_points_one_with_a_bug_keep_five_artefacts_and_the_failed_row_locally_and_on_dask(base, tmp_path,
                                                                                              monkeypatch):
    distributed = pytest.importorskip("distributed")
    import hydrosize.simulation
    from hydrosize.executors import make_executor
    from hydrosize.sweep import run_sweep

    simulate = hydrosize.simulation.simulate

    def buggy(case, **options):
        if case.spec.load.attached_mass_kg == 122:
            raise KeyError("a bug at 122 kg")
        return simulate(case, **options)

    monkeypatch.setattr(hydrosize.simulation, "simulate", buggy)   # forked workers and Dask's threads see it
    axes = [SweepAxis.parse("load.attached_mass_kg=0,41,82,122,245,368")]
    runs = {"local": make_executor(2)}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        runs["dask"] = make_executor(scheduler=cluster)
        for where, executor in runs.items():
            try:
                result = run_sweep(base, axes, "simulate", tmp_path / where, executor)
            finally:
                executor.close()
            rows = _table(result.summary_csv)
            assert [row["status"] for row in rows] == ["ok", "ok", "ok", "failed", "ok", "ok"], where
            assert rows[3]["error"].startswith("KeyError: 'a bug at 122 kg'"), rows[3]["error"]
            assert len(list((tmp_path / where).glob("*/sim.h5"))) == 5, where
    strip = lambda rows: [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]  # noqa: E731
    assert strip(_table(tmp_path / "local" / "summary.csv")) == strip(_table(tmp_path / "dask" / "summary.csv"))


def test_sigterm_on_a_dask_cluster_keeps_the_finished_points_and_resume_completes_them(tmp_path):
    distributed = pytest.importorskip("distributed")
    import subprocess

    spec = tmp_path / "slow.yaml"
    spec.write_text(SLOW)
    out = tmp_path / "cut"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        on_dask = ("--scheduler", cluster.scheduler_address)
        _stopped_after_the_second_point(_sweep_command(spec, out, *on_dask), out)
        resumed = subprocess.run(_sweep_command(spec, out, *on_dask, "--resume"), capture_output=True, text=True,
                                 timeout=300)
        assert resumed.returncode == 0, resumed.stderr
    rows = _table(out / "summary.csv")
    assert [row["status"] for row in rows] == ["ok"] * 6
    assert [row["load.attached_mass_kg"] for row in rows] == ["0", "41", "82", "122", "245", "368"]


def test_workers_lost_mid_point_on_dask_fail_those_points_keep_the_rest_and_resume_completes_them(tmp_path):
    distributed = pytest.importorskip("distributed")
    import os
    import signal

    import dask

    from hydrosize.executors import make_executor
    from hydrosize.sweep import run_sweep

    spec = tmp_path / "slow.yaml"
    spec.write_text(SLOW)   # each point about 0.4 s: both workers are inside a point when they are killed
    case, axes, out = load_case(spec), [SweepAxis.parse(SLOW_LOADS)], tmp_path / "lost"
    # No retries: a task whose worker dies is lost at once (Dask's KilledWorker), as after its retries.
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}), distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        killed = []

        def kill_the_workers(done, total):
            if done == 1 and not killed:
                killed.extend(nanny.pid for nanny in cluster.workers.values())
                for pid in killed:
                    os.kill(pid, signal.SIGKILL)     # their nannies start new ones

        executor = make_executor(scheduler=cluster)
        try:
            first = run_sweep(case, axes, "simulate", out, executor, progress=kill_the_workers)
            rows = _table(first.summary_csv)
            lost = [row for row in rows if row["status"] == "failed"]
            assert killed and lost and len(lost) < 6, rows
            assert all("KilledWorker" in row["error"] for row in lost), lost
            kept = {row["point"]: (out / row["point"] / "sim.h5").stat().st_mtime_ns
                    for row in rows if row["status"] == "ok"}
            assert len(kept) + len(lost) == 6
            resumed = run_sweep(case, axes, "simulate", out, executor, resume=True)
        finally:
            executor.close()
    assert [row["status"] for row in _table(resumed.summary_csv)] == ["ok"] * 6
    assert all((out / point / "sim.h5").stat().st_mtime_ns == mtime for point, mtime in kept.items())  # not rerun
