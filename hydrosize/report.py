"""One Markdown page per case: every stage's key numbers and figures, read
from the artefacts in ``runs/<case>/``."""
from __future__ import annotations

from pathlib import Path

from hydrosize.artefacts import atomic_path
from hydrosize.errors import UserError
from hydrosize.stages import STAGES

__all__ = ["write_report"]


def _figures(folder: Path, stem: str) -> list:
    return [f"![{p.stem}]({p.name})" for p in sorted(folder.glob(f"{stem}*.png"))]


def write_report(folder, name: str) -> Path:
    """Write ``<folder>/report.md`` from the artefacts of every registered stage found there.

    Parameters
    ----------
    folder : path-like
        A case's artefact folder (``runs/<case>``).
    name : str
        The case's name, for the title.

    Returns
    -------
    Path

    Raises
    ------
    UserError
        No artefact in the folder, or one that cannot be read.
    """
    folder = Path(folder)
    lines = [f"# {name}", "", f"Artefacts in `{folder}`; figures beside them.", ""]
    found = 0
    for stage in STAGES:
        path = folder / stage.artefact
        if not path.is_file():
            continue
        found += 1
        result = stage.result_type().read(path)
        lines += [f"## {stage.title}", "", *result.report_lines(), "", *_figures(folder, Path(stage.artefact).stem), ""]
    if not found:
        raise UserError(f"{folder}: no artefacts to report on; run the pipeline first")
    path = folder / "report.md"
    with atomic_path(path) as tmp:
        tmp.write_text("\n".join(lines))
    return path
