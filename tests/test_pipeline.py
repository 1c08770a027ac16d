"""The pipeline reruns only what changed: a second run does nothing, and
editing one section reruns the stages that read it and those after."""
import copy

import h5py
import pytest
from typer.testing import CliRunner

from hydrosize.cli import app
from hydrosize.specs import LoadedCase

runner = CliRunner()

CASE = """
name: tiny
circuit: {{configuration: 1}}
load: {{attached_mass_kg: 245}}
signal: {{kind: step, amplitude_v: 2.0, start_s: 0.05, duration_s: 0.5}}
output: {{directory: {out}}}
optimize:
  parameters: {{pocv_a.pilot_ratio: [1, 5]}}
  max_evals: {evals}
  workers: 1
identify:
  loads_kg: [0]
  amplitudes_v: [{amplitude}]
  asymmetric: null
  chirp: {{duration_s: 20, omega_min_rad_s: 1.0}}
  workers: 1
qft:
  family_from: unused.h5
  controller: {{mode: given, gain: {qft_gain}, zeros_rad_s: [10], integrators: 1}}
  prefilter: {{mode: given, gain: 1}}
closed_loop:
  loads_kg: [0]
  references_m_s: [{reference}]
  duration_s: 0.6
  workers: 1
"""


def _run(spec):
    result = runner.invoke(app, ["pipeline", str(spec)])
    assert result.exit_code == 0, result.output
    return {line.split()[0]: line.split()[1] for line in result.output.splitlines() if line.split()[0] in
            ("optimize", "identify", "qft-design", "closed-loop")}


def test_a_second_run_does_nothing_and_edits_rerun_only_what_depends_on_them(tmp_path):
    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    def write(evals=6, reference=0.03, amplitude=2.68, qft_gain=300):
        spec.write_text(CASE.format(out=out, evals=evals, reference=reference, amplitude=amplitude,
                                    qft_gain=qft_gain))

    everything = {"optimize": "ran", "identify": "ran", "qft-design": "ran", "closed-loop": "ran"}
    nothing = {stage: "skipped" for stage in everything}
    write()
    assert _run(spec) == everything
    assert (out / "optimize.h5").is_file() and (out / "optimised.yaml").is_file()
    assert _run(spec) == nothing
    # The closed loop reads the optimised circuit.
    with h5py.File(out / "closed_loop.h5") as f:
        with h5py.File(out / "optimize.h5") as g:
            best = g["parameters/best"][0]
        assert f"pilot_ratio: {best}" in f.attrs["spec_yaml"]
    # The closed loop runs the pipeline's qft.h5 design.
    with h5py.File(out / "closed_loop.h5") as f:
        assert f["controller/gain"][()] == 300 and f["controller"].attrs["integrators"] == 1
    write(reference=-0.03)  # the closed_loop section only
    assert _run(spec) == {**nothing, "closed-loop": "ran"}
    write(reference=-0.03, qft_gain=250)  # the qft section: the design and the loop after it
    assert _run(spec) == {**nothing, "qft-design": "ran", "closed-loop": "ran"}
    write(reference=-0.03, qft_gain=250, amplitude=1.18)  # identify: and everything after it
    assert _run(spec) == {**nothing, "identify": "ran", "qft-design": "ran", "closed-loop": "ran"}
    write(evals=8, reference=-0.03, qft_gain=250, amplitude=1.18)  # the optimize section
    assert _run(spec) == everything
    assert _run(spec) == nothing


def test_unknown_stage_exits_2(tmp_path):
    spec = tmp_path / "tiny.yaml"
    spec.write_text(CASE.format(out=tmp_path / "runs", evals=6, reference=0.03, amplitude=2.68, qft_gain=300))
    result = runner.invoke(app, ["pipeline", str(spec), "--stages", "optimise"])
    assert result.exit_code == 2 and "unknown stage 'optimise'" in result.output


def test_report_summarises_every_stage_that_ran(tmp_path):
    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    spec.write_text(CASE.format(out=out, evals=6, reference=0.03, amplitude=2.68, qft_gain=300))
    assert runner.invoke(app, ["pipeline", str(spec)]).exit_code == 0
    (out / "identify.h5").unlink()
    result = runner.invoke(app, ["report", str(spec)])
    assert result.exit_code == 0, result.output
    text = (out / "report.md").read_text()
    assert "## Valve sizing (optimize)" in text and "## QFT design" in text and "## Closed loop" in text
    assert "## Identification" not in text  # its artefact is gone
    with h5py.File(out / "optimize.h5") as f:
        assert f"{f.attrs['best_objective']:.4g} m/s³" in text
    empty = tmp_path / "empty.yaml"
    empty.write_text(f"circuit: {{configuration: 1}}\noutput: {{directory: {tmp_path / 'none'}}}\n")
    result = runner.invoke(app, ["report", str(empty)])
    assert result.exit_code == 2 and "no artefacts to report on" in result.output


def _circuit_mutations(spec):
    """Every numeric field of the circuit, each changed within its allowed range: (path, spec)."""
    from pydantic import BaseModel, ValidationError

    from hydrosize.specs import CaseSpec

    def leaves(model, prefix):
        for name in type(model).model_fields:
            value = getattr(model, name)
            if isinstance(value, BaseModel):
                yield from leaves(value, prefix + [name])
            elif isinstance(value, (int, float)) and not isinstance(value, bool) and name != "configuration":
                yield prefix + [name], value

    base = spec.model_dump(mode="json")
    for path, value in leaves(spec.circuit, ["circuit"]):
        for candidate in (value * 1.05, value * 0.95, value + 1.0, 0.5, 1e-3):   # 1e-3: a field of 0 bounded near it
            data = copy.deepcopy(base)
            node = data
            for part in path[:-1]:
                node = node[part]
            node[path[-1]] = type(value)(candidate) if isinstance(value, int) else candidate
            if node[path[-1]] == value:
                continue
            try:
                yield ".".join(path), CaseSpec.model_validate(data)
                break
            except ValidationError:
                continue
        else:
            raise AssertionError(f"no valid change of {'.'.join(path)}")


@pytest.mark.parametrize("with_optimize", [True, False], ids=["with-optimize", "without-optimize"])
def test_editing_any_circuit_field_reruns_every_stage_that_simulates(tmp_path, with_optimize):
    from hydrosize.pipeline import run_pipeline, staleness
    from hydrosize.specs import load_case

    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    text = CASE.format(out=out, evals=4, reference=0.03, amplitude=2.68, qft_gain=300)
    if not with_optimize:
        text = text.split("optimize:")[0] + "identify:" + text.split("identify:")[1]
    spec.write_text(text)
    case = load_case(spec)
    assert (case.spec.optimize is not None) == with_optimize
    chosen = run_pipeline(case)
    assert [o.action for o in chosen.outcomes] == ["ran"] * len(chosen.outcomes)
    stages = {STAGE.name: STAGE for STAGE in _pipeline_stages()}
    assert all(staleness(case, stages[o.stage], out)[0] for o in chosen.outcomes)
    mutations = list(_circuit_mutations(case.spec))
    assert len(mutations) > 40
    for path, mutated in mutations:
        edited = LoadedCase(mutated, case.path)
        for outcome in chosen.outcomes:
            stage = stages[outcome.stage]
            up_to_date = staleness(edited, stage, out)[0]
            assert up_to_date == (not stage.simulates), f"{path}: {stage.name} up to date: {up_to_date}"
    # One edit for real: every stage that simulates reruns (and the QFT design after
    # the identification it reads).
    path, mutated = mutations[0]
    rerun = run_pipeline(LoadedCase(mutated, case.path))
    assert all(o.action == "ran" for o in rerun.outcomes if stages[o.stage].simulates), path


def _pipeline_stages():
    from hydrosize.stages import PIPELINE
    return PIPELINE


def test_a_closed_loop_with_its_own_controller_is_not_given_the_pipelines_design(tmp_path):
    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    text = CASE.format(out=out, evals=4, reference=0.03, amplitude=2.68, qft_gain=300)
    text = text.split("optimize:")[0] + "identify:" + text.split("identify:")[1]
    spec.write_text(text.replace("closed_loop:\n", "closed_loop:\n  controller: {gain: 150, zeros_rad_s: [10], "
                                                  "integrators: 1}\n"))
    assert _run(spec) == {"identify": "ran", "qft-design": "ran", "closed-loop": "ran"}
    with h5py.File(out / "closed_loop.h5") as f:
        assert f.attrs["controller_source"] == "spec"


def test_every_file_a_section_names_is_hashed_into_the_staleness(tmp_path):
    from hydrosize.pipeline import referenced_files, staleness
    from hydrosize.specs import load_case
    from hydrosize.stages import BY_NAME

    record = tmp_path / "command.csv"
    record.write_text("t,u\n0,0\n0.2,1\n0.5,1\n")
    spec = tmp_path / "csv.yaml"
    spec.write_text(f"circuit: {{configuration: 1}}\nsignal: {{kind: csv, path: command.csv}}\n"
                    f"output: {{directory: {tmp_path / 'runs'}}}\n"
                    "optimize: {parameters: {pocv_a.pilot_ratio: [1, 5]}, max_evals: 3, workers: 1}\n")
    case = load_case(spec)
    stage = BY_NAME["optimize"]
    assert referenced_files(case, stage.reads) == [record]
    assert _run(spec) == {"optimize": "ran"}
    assert staleness(case, stage, tmp_path / "runs")[0]
    record.write_text("t,u\n0,0\n0.2,2\n0.5,2\n")  # the rig record changed, the spec did not
    assert not staleness(case, stage, tmp_path / "runs")[0]
    assert _run(spec) == {"optimize": "ran"}


def _pipeline_outcomes(spec):
    result = runner.invoke(app, ["pipeline", str(spec)])
    assert result.exit_code == 0, result.output
    return result.output


def test_the_pipeline_checks_the_files_it_uses(tmp_path):
    # Issue 17: a deleted or edited optimised.yaml, an edited or corrupted artefact are noticed.
    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    spec.write_text(CASE.format(out=out, evals=6, reference=0.03, amplitude=2.68, qft_gain=300))
    _run(spec)
    handed_on = (out / "optimised.yaml").read_text()
    (out / "optimised.yaml").unlink()
    output = _pipeline_outcomes(spec)
    assert "optimised.yaml was missing, edited or from another run: rewritten from optimize.h5" in output
    assert (out / "optimised.yaml").read_text() == handed_on
    (out / "optimised.yaml").write_text(handed_on + "# edited by hand\n")
    assert "rewritten from optimize.h5" in _pipeline_outcomes(spec)
    assert (out / "optimised.yaml").read_text() == handed_on
    assert _run(spec) == {s: "skipped" for s in ("optimize", "identify", "qft-design", "closed-loop")}
    # An in-place edit of an artefact: its stage reruns, and so does every stage after it.
    with h5py.File(out / "identify.h5", "r+") as f:
        f.attrs["edited_by_hand"] = 1
    assert _run(spec) == {"optimize": "skipped", "identify": "ran", "qft-design": "ran", "closed-loop": "ran"}
    # A corrupted one (bytes flipped in the middle; its attributes still read): rerun.
    data = bytearray((out / "identify.h5").read_bytes())
    middle = len(data) // 2
    data[middle:middle + 64] = bytes(b ^ 0xFF for b in data[middle:middle + 64])
    (out / "identify.h5").write_bytes(bytes(data))
    assert _run(spec)["identify"] == "ran"


def test_stray_temporaries_of_a_killed_writer_are_removed_and_artefacts_honour_the_umask(tmp_path):
    import os
    import socket
    import subprocess

    from hydrosize.artefacts import atomic_path

    target = tmp_path / "optimize.h5"
    dead = subprocess.Popen(["true"])  # a writer that is gone
    dead.wait()
    host = socket.gethostname()
    stray = tmp_path / f".optimize.h5.{dead.pid}@{host}.abcd.tmp"
    stray.write_bytes(b"half a file")
    alive = tmp_path / f".optimize.h5.{os.getpid()}@{host}.efgh.tmp"  # a concurrent writer's: left alone
    alive.write_bytes(b"being written")
    elsewhere = tmp_path / f".optimize.h5.{dead.pid}@not-{host}.ijkl.tmp"  # another host's: its pids mean nothing
    elsewhere.write_bytes(b"being written there")
    old = os.umask(0o027)
    try:
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"artefact")
    finally:
        os.umask(old)
    assert not stray.exists() and alive.exists() and elsewhere.exists()
    assert target.read_bytes() == b"artefact" and (target.stat().st_mode & 0o777) == 0o640


def test_a_stop_asked_for_during_a_stage_ends_the_chain_after_it(tmp_path):
    from hydrosize.pipeline import run_pipeline
    from hydrosize.specs import load_case

    spec = tmp_path / "tiny.yaml"
    spec.write_text(CASE.format(out=tmp_path / "runs", evals=6, reference=0.03, amplitude=2.68, qft_gain=300))
    done = []
    with pytest.raises(KeyboardInterrupt):
        run_pipeline(load_case(spec), report=done.append, stop_requested=lambda: len(done) >= 2)
    # The two stages that ran are kept; nothing after them started.
    assert [o.stage for o in done] == ["optimize", "identify"]
    assert (tmp_path / "runs" / "identify.h5").is_file() and not (tmp_path / "runs" / "qft.h5").exists()


def test_a_stage_takes_upstream_results_in_memory_when_they_ran_and_artefacts_when_up_to_date(tmp_path, monkeypatch):
    import importlib
    from pathlib import Path

    from hydrosize.artefacts import StageResult, same_contents
    from hydrosize.pipeline import run_pipeline
    from hydrosize.specs import load_case
    from hydrosize.stages import BY_NAME

    spec = tmp_path / "tiny.yaml"
    out = tmp_path / "runs"
    spec.write_text(CASE.format(out=out, evals=4, reference=0.03, amplitude=2.68, qft_gain=300))
    received = {}
    for name in ("identify", "qft-design", "closed-loop"):
        module, function = BY_NAME[name].runner.split(":")
        package = importlib.import_module(module)
        original = getattr(package, function)

        def recording(case, *, _name=name, _run=original, **kwargs):
            received[_name] = {key: type(value) for key, value in (kwargs.get("inputs") or {}).items()}
            return _run(case, **kwargs)
        monkeypatch.setattr(package, function, recording)
    run_pipeline(load_case(spec))
    assert all(issubclass(kind, StageResult) for kinds in received.values() for kind in kinds.values()), received
    assert set(received["closed-loop"]) == {"optimize", "qft-design"} and set(received["identify"]) == {"optimize"}
    in_memory = tmp_path / "in_memory.h5"
    (out / "closed_loop.h5").rename(in_memory)
    received.clear()
    run_pipeline(load_case(spec))   # only the closed loop (its artefact is gone): its inputs are artefacts
    assert list(received) == ["closed-loop"] and all(issubclass(kind, Path) for kind in received["closed-loop"].values())
    # The same loop, but for where it says its controller came from (this run's design, then qft.h5).
    stamps = ("created_utc", "hydrosize_version", "controller_source")
    assert same_contents(in_memory, out / "closed_loop.h5", ignore_attrs=stamps, timings=False) == []
    with h5py.File(in_memory) as f, h5py.File(out / "closed_loop.h5") as g:
        assert "qft-design result" in f.attrs["controller_source"] and str(g.attrs["controller_source"]).endswith("qft.h5")


@pytest.mark.long
@pytest.mark.parametrize("name, least_settled", [("demo", 4), ("cbv_pipeline", 20), ("pocv_pipeline", 19)])
def test_the_shipped_pipelines_design_a_controller_that_meets_every_spec_and_settles(tmp_path, name, least_settled):
    # make demo / make pipeline CASE=configs/<name>.yaml as a user runs it, its artefacts in tmp_path: the
    # automatic design meets every spec as the 1 kHz controller that runs, and the loop settles (the
    # search once parked the PI zero at 1e-3 rad/s: a 2-3 % error through every run, and pocv_pipeline's
    # design refused by a sampled check that misread z-poles near 1). Configuration 1 extending at 368 kg
    # and +0.03 m/s is still creeping at 6 s (docs/closed-loop.md).
    import yaml

    from conftest import CONFIGS

    data = yaml.safe_load((CONFIGS / f"{name}.yaml").read_text())
    data["output"] = {"directory": str(tmp_path / "runs")}
    data["qft"]["family_from"] = str(tmp_path / "runs" / "identify.h5")
    spec = tmp_path / f"{name}.yaml"
    spec.write_text(yaml.safe_dump(data))
    result = runner.invoke(app, ["pipeline", str(spec)])
    assert result.exit_code == 0, result.output
    lines = {line.split()[0]: line for line in result.output.splitlines() if line.strip()}
    assert "all specs met: True" in lines["qft-design"], lines["qft-design"]
    settled = int(lines["closed-loop"].split(" of ")[0].split()[-1])
    assert settled >= least_settled, lines["closed-loop"]
