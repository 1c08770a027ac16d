"""The toy stage's result."""
from dataclasses import dataclass

from hydrosize.artefacts import StageResult


@dataclass
class ToyResult(StageResult):
    """The scaled peak velocity."""

    KIND = "toy"
    LAYOUT = ("hydrosize.toy.artefact:fill", "hydrosize.toy.artefact:read")
    FIGURES = {"": "hydrosize.toy.artefact:figure"}

    spec: object
    scaled_peak_m_s: float

    def summary(self) -> list:
        return [f"toy: scaled peak velocity {self.scaled_peak_m_s:.6g} m/s"]

    def metrics(self) -> dict:
        return {"scaled_peak_m_s": self.scaled_peak_m_s}
