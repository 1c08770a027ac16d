"""The ``codesign`` section: the valves and the scheduled controllers designed together,
against the sequential thesis chain (issue 18)."""
from __future__ import annotations

from typing import Literal, Optional

from pydantic import Field

from hydrosize.specs.base import Section, WorkerCount

__all__ = ["CodesignSpec"]


class CodesignSpec(Section):
    """Co-design: alternate sizing the valves for the closed loop (``optimize`` with the
    closed-loop objective) and designing a QFT controller and prefilter per direction on the
    model linearised at ``mean_speed_m_s`` (``identify`` with ``linearised``, then ``qft``);
    compared on the ``verify`` grid with the sequential chain (RMS-jerk sizing, the
    ``identify`` section's experiments, one ``qft`` design)."""

    mean_speed_m_s: float = Field(0.03, gt=0, le=1, description="The steady motion each direction's family is linearised about, m/s.")
    rounds: int = Field(1, ge=1, le=5, description="Alternations of sizing and design (valves fixed); the last design is made on the final valves.")
    redesign: Literal["round", "candidate"] = Field("round", description="When the controllers are designed while the valves are sized: round, once per round (the sizing holds the round's pair fixed, the final choice may switch each direction's family); candidate, for every candidate circuit (each direction's family of the round's kind identified on it, its QFT design started from the round's): about 3 times the time, and worse on both shipped cases (docs/codesign.md).")
    max_evals: Optional[int] = Field(None, ge=1, le=1_000_000, description="Each sizing round's evaluation budget; default optimize.max_evals.")
    sequential: bool = Field(True, description="Also run the sequential chain, and compare.")
    workers: WorkerCount = Field(-1, description="Worker processes for the sizing and the experiments; -1: every core.")
