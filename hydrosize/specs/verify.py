"""The ``verify`` section: the nonlinear closed loop over a grid of the operating map."""
from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from hydrosize.specs.base import Section, WorkerCount

__all__ = ["VerifySpec"]

Direction = Literal["extension", "retraction"]


class VerifySpec(Section):
    """Loads x reference speeds x directions, each a closed-loop step run with the case's
    ``closed_loop`` settings (controller, prefilter, envelope, sampling), passed or failed
    against the T_L/T_U envelope."""

    loads_kg: list[Annotated[float, Field(ge=0, le=1e5)]] = Field(
        [0, 41, 122, 245, 368], min_length=1, max_length=200, description="Attached masses of the grid, kg.")
    speeds_m_s: list[Annotated[float, Field(gt=0, le=10)]] = Field(
        [0.015, 0.03, 0.045], min_length=1, max_length=200,
        description="Reference step sizes of the grid, m/s (magnitudes: each runs in every direction listed).")
    directions: list[Direction] = Field(["extension", "retraction"], min_length=1, max_length=2,
                                        description="extension (positive steps), retraction (negative), or both.")
    workers: WorkerCount = Field(-1, description="Worker processes; -1: every core.")

    @model_validator(mode="after")
    def _distinct(self):
        for name in ("loads_kg", "speeds_m_s", "directions"):
            values = getattr(self, name)
            if len(set(values)) != len(values):
                raise ValueError(f"verify.{name}: a value is listed twice")
        return self

    def references_m_s(self) -> list:
        """The signed reference steps, extension first."""
        signs = [1.0 if d == "extension" else -1.0 for d in self.directions]
        return [sign * speed for sign in signs for speed in self.speeds_m_s]
