"""The result of ``codesign``: the co-designed and the sequential chain on one ``verify`` grid."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult
from hydrosize.codesign.problem import SCORE_TOLERANCE

__all__ = ["CodesignResult"]



@dataclass(eq=False)
class CodesignResult(StageResult):
    """The chains of :mod:`hydrosize.codesign.chain` and their comparison.

    Attributes
    ----------
    chains : list of ChainResult
        ``co-design`` first, then ``sequential`` if it ran.
    objective_label, objective_unit : str
        What a point's score is.
    wall_time_s : float
    spec : CaseSpec
    """

    KIND = "codesign"
    LAYOUT = ("hydrosize.codesign.artefact:fill_codesign", "hydrosize.codesign.artefact:read_codesign")
    FIGURES = {"comparison": "hydrosize.codesign.plots:comparison_figure"}

    chains: list
    objective_label: str = "closed-loop score"
    objective_unit: str = "-"
    wall_time_s: float = float("nan")
    spec: Optional[object] = None

    def chain(self, name: str):
        """The chain called ``name``.

        Parameters
        ----------
        name : str
            ``co-design`` or ``sequential``.
        """
        return next(c for c in self.chains if c.name == name)

    @property
    def compared(self) -> bool:
        """Whether the sequential chain ran beside the co-design."""
        return any(c.name == "sequential" for c in self.chains)

    def worse_points(self) -> list:
        """``(direction, load, speed, co-design score, sequential score)`` where the co-design scores
        worse than the sequential chain (beyond :data:`SCORE_TOLERANCE`); empty without a comparison."""
        if not self.compared:
            return []
        ours, theirs = self.chain("co-design"), self.chain("sequential")
        grid = ours.verification
        worse = []
        for i, direction in enumerate(grid.directions):
            for j, load in enumerate(grid.loads_kg):
                for k, speed in enumerate(grid.speeds_m_s):
                    a, b = ours.scores[i, j, k], theirs.scores[i, j, k]
                    if a > b + SCORE_TOLERANCE:
                        worse.append((direction, load, speed, float(a), float(b)))
        return worse

    def _chain_line(self, chain) -> str:
        passed = chain.verification.passed
        values = ", ".join(f"{name} {value:.4g}" for name, value in chain.parameters.items())
        unit = "" if self.objective_unit in ("1", "-") else f" {self.objective_unit}"
        return (f"  {chain.name:>10}: mean {self.objective_label} {chain.mean_score:.4g}{unit}, "
                f"worst {np.max(chain.scores):.4g}; {int(passed.sum())} of {passed.size} points inside the envelope; "
                f"{chain.evaluations} candidate circuits in {chain.wall_time_s:.0f} s; valves {values}")

    def summary(self) -> list:
        """Each chain's mean and worst score, envelope passes and valves, then the comparison."""
        ours = self.chain("co-design")
        grid = ours.verification
        lines = [f"codesign: {len(self.chains)} chain(s) on the verify grid ({ours.scores.size} points: "
                 f"{len(grid.loads_kg)} loads x {len(grid.speeds_m_s)} speeds x {len(grid.directions)} direction(s)), "
                 f"each point scored by the {self.objective_label} ({self.objective_unit})"]
        lines += [self._chain_line(chain) for chain in self.chains]
        for chain in self.chains:
            lines += [f"  {chain.name} controller, {line}" for line in chain.controllers]
        if self.compared:
            theirs = self.chain("sequential")
            worse = self.worse_points()
            gain = 100 * (1 - ours.mean_score / theirs.mean_score) if theirs.mean_score > 0 else float("nan")
            lines.append(f"  co-design no worse at {ours.scores.size - len(worse)} of {ours.scores.size} points; "
                         f"mean score {ours.mean_score:.4g} against {theirs.mean_score:.4g} ({gain:+.3g} % better)")
        return lines

    def failures(self) -> list:
        """The points where the co-design is worse than the sequential chain, and the co-design's
        points outside the envelope (``verify``'s lines)."""
        lines = [f"codesign: worse than the sequential chain at {d} {m:g} kg {s:g} m/s: {a:.4g} against {b:.4g}"
                 for d, m, s, a, b in self.worse_points()]
        return lines + [line.replace("verify:", "codesign (co-design's loop):", 1)
                        for line in self.chain("co-design").verification.failures()]

    def metrics(self) -> dict:
        """Each chain's mean and worst score and envelope passes; the points the co-design is worse at."""
        out = {}
        for chain in self.chains:
            key = chain.name.replace("-", "")
            out[f"{key}_mean_score"] = chain.mean_score
            out[f"{key}_worst_score"] = float(np.max(chain.scores))
            out[f"{key}_passed"] = int(chain.verification.passed.sum())
        if self.compared:
            out["codesign_worse_points"] = len(self.worse_points())
        return out

    def report_lines(self) -> list:
        """Markdown: the chains side by side, point by point."""
        lines = [*(line.strip() for line in self.summary()[1:]), ""]
        grid = self.chain("co-design").verification
        names = [c.name for c in self.chains]
        lines += ["| direction | load (kg) | speed (m/s) | " + " | ".join(f"{n} score" for n in names) + " | "
                  + " | ".join(f"{n} envelope" for n in names) + " |",
                  "|---|---|---|" + "---|" * (2 * len(names))]
        for i, direction in enumerate(grid.directions):
            for j, load in enumerate(grid.loads_kg):
                for k, speed in enumerate(grid.speeds_m_s):
                    scores = " | ".join(f"{c.scores[i, j, k]:.4g}" for c in self.chains)
                    inside = " | ".join("pass" if c.verification.passed[i, j, k] else "FAIL" for c in self.chains)
                    lines.append(f"| {direction} | {load:g} | {speed:g} | {scores} | {inside} |")
        return lines + [""]
