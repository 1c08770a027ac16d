"""The ``identify`` stage's registry entry (collected by :mod:`hydrosize.stages`)."""
from hydrosize.entries import CIRCUIT_SECTIONS, Stage

__all__ = ["STAGE"]

STAGE = Stage(name="identify", section="identify", runner="hydrosize.identify:identify_plants",
              result="hydrosize.identify:IdentificationResult", artefact="identify.h5", kind="identification",
              inputs=("calibrate", "optimize"), reads=CIRCUIT_SECTIONS + ("identify",), docs="docs/identify.md",
              title="Identification",
              help="Identify the plant family: chirp experiments (model grid or rig records), frequency responses "
                   "with coherence, transfer-function fits, time-domain checks.",
              order=4, preflight="hydrosize.preflight:chirp_runs")
