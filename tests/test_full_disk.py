"""A full disk is an error, not a crash: on a 1 MB tmpfs as ``output.directory``,
simulate, optimize and the pipeline each end with one line and exit 1, no segfault
(HDF5 builds the artefact in memory; only plain writes meet the disk), no temporary
left, and an artefact and its handed-on spec are replaced together or not at all.
Skipped where the test cannot mount a tmpfs (not root, or no mount permission)."""
import shutil
import subprocess
import sys

import pytest

from hydrosize.artefacts import handed_on_matches

CASE = """
name: full
circuit: {{configuration: 2}}
load: {{attached_mass_kg: 245}}
signal: {{kind: multistep}}
solver: {{output_rate_hz: {rate}}}
output: {{directory: {out}}}
optimize: {{parameters: {{cbv_a.screw_turns: [1.5, 3]}}, max_evals: {evals}, workers: 1}}
"""


@pytest.fixture
def tiny_disk(tmp_path):
    mount = tmp_path / "tiny"
    mount.mkdir()
    if shutil.which("mount") is None or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
                                                       capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        yield mount
    finally:
        subprocess.run(["umount", str(mount)], capture_output=True)


def _run(*args):
    return subprocess.run([sys.executable, "-m", "hydrosize", *map(str, args), "--quiet"] if args[0] != "pipeline"
                          else [sys.executable, "-m", "hydrosize", *map(str, args)],
                          capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("command", ["simulate", "optimize", "pipeline"])
def test_a_full_disk_is_one_line_and_exit_1_with_nothing_half_written(tiny_disk, tmp_path, command):
    spec = tmp_path / "full.yaml"
    spec.write_text(CASE.format(rate=1000, out=tiny_disk / "run", evals=4))
    done = _run(command, spec)
    assert done.returncode == 1, (done.returncode, done.stderr[-2000:])     # not 139 (a segfault)
    errors = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(errors) == 1 and errors[0].startswith("error: ") and "No space left on device" in errors[0], done.stderr
    assert "Traceback" not in done.stderr
    assert not list((tiny_disk / "run").glob("*")), list((tiny_disk / "run").iterdir())  # no artefact, no temporary


def test_an_artefact_and_its_handed_on_spec_are_replaced_together_or_not_at_all(tiny_disk, tmp_path):
    spec = tmp_path / "full.yaml"
    spec.write_text(CASE.format(rate=200, out=tiny_disk / "run", evals=3))
    assert _run("optimize", spec).returncode == 0
    artefact, handed_on = tiny_disk / "run" / "optimize.h5", tiny_disk / "run" / "optimised.yaml"
    before = artefact.read_bytes(), handed_on.read_bytes()
    spec.write_text(CASE.format(rate=1000, out=tiny_disk / "run", evals=4))   # its artefact cannot fit
    done = _run("optimize", spec)
    assert done.returncode == 1 and "No space left on device" in done.stderr, done.stderr
    assert (artefact.read_bytes(), handed_on.read_bytes()) == before and handed_on_matches(artefact)
    assert sorted(p.name for p in (tiny_disk / "run").iterdir()) == ["optimised.yaml", "optimize.h5"]
