"""The ``qft-design`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import Stage

__all__ = ["STAGE"]

STAGE = Stage(name="qft-design", section="qft", runner="hydrosize.qft:design_qft", result="hydrosize.qft:QftResult",
              artefact="qft.h5", kind="qft_design", inputs=("identify",), reads=("qft",), docs="docs/qft.md",
              title="QFT design", help="Design or analyse a QFT controller and prefilter for a plant family.",
              parallel=False,
              order=5)
