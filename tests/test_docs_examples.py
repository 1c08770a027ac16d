"""Every example in README.md and docs/ runs: each Python block is executed
(in a scratch folder beside the shipped configs), and each ``hydrosize ...``
command line of a shell block names a real command and real options."""
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _blocks(language):
    for page in PAGES:
        for number, match in enumerate(re.finditer(rf"```{language}\n(.*?)```", page.read_text(), re.S)):
            yield pytest.param(match.group(1), id=f"{page.name}-{number}")


@pytest.mark.parametrize("source", list(_blocks("python")))
def test_python_example_runs(source, tmp_path, monkeypatch):
    (tmp_path / "configs").symlink_to(ROOT / "configs")
    monkeypatch.chdir(tmp_path)
    exec(compile(source, "example", "exec"), {"__name__": "example"})


def _command_lines():
    for page in PAGES:
        for block in re.findall(r"```(?:sh|bash|console)\n(.*?)```", page.read_text(), re.S):
            for line in block.replace("\\\n", " ").splitlines():
                line = line.split("#", 1)[0].strip()
                if line.startswith("hydrosize ") or ".venv/bin/hydrosize " in line:
                    yield pytest.param(line, id=f"{page.name}: {line[:60]}")


@pytest.mark.parametrize("line", list(_command_lines()))
def test_command_line_example_names_real_options(line):
    from typer.main import get_command

    from hydrosize.cli import app

    words = line.split("hydrosize ", 1)[1].split()
    commands = get_command(app).commands
    if words[0].startswith("--"):
        assert words[0] in ("--version", "--help"), line
        return
    assert words[0] in commands, f"{line}: no command {words[0]!r}"
    known = {name for param in commands[words[0]].params for name in param.opts} | {"--help"}
    for word in words[1:]:
        option = word.strip("[]|").split("=")[0]
        if option.startswith("--"):
            assert option in known, f"{line}: {words[0]} has no option {option}"
