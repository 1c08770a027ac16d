"""The ``codesign`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="codesign", section="codesign", runner="hydrosize.codesign:run_codesign",
              result="hydrosize.codesign:CodesignResult", artefact="codesign.h5", kind="codesign", inputs=("calibrate",),
              reads=CIRCUIT_SECTIONS + ("signal", "optimize", "identify", "qft", "closed_loop", "verify", "codesign"),
              docs="docs/codesign.md", title="Co-design against the sequential chain",
              help="Design the valves and a controller per direction together (closed-loop sizing alternated with QFT "
                   "designs on the linearised circuit) and run the sequential thesis chain beside it; both on the verify "
                   "grid, point by point; exits 1 where the co-design is worse or leaves the envelope.",
              order=8)
