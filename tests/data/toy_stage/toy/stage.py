"""The ``toy`` stage's registry entry."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

STAGE = Stage(name="toy", section="toy", runner="hydrosize.toy.run:run_toy", result="hydrosize.toy.result:ToyResult",
              artefact="toy.h5", kind="toy", inputs=(), reads=CIRCUIT_SECTIONS + ("signal", "toy"),
              docs="docs/toy.md", title="Toy", help="A toy stage: the case's peak velocity, scaled.",
              parallel=False, order=100, preflight="hydrosize.preflight:signal_runs",
              section_type="hydrosize.toy.spec:ToySpec")
