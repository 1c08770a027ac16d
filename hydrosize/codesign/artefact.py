"""The ``codesign.h5`` layout (``kind="codesign"``).

Root attributes ``objective_label``, ``objective_unit``, ``wall_time_s``; one group per
chain (``co-design``, ``sequential``) with attributes ``evaluations``, ``wall_time_s``,
datasets ``parameter_names``/``parameter_values`` (the sized valves, SI), ``controllers``
and ``steps`` (texts; their wall times in the attribute ``steps_wall_time_s``, NaN
where untimed), ``scores`` ``(directions, loads, speeds)``, and ``verify/``: the
whole ``verify.h5`` layout of its grid.
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, put_texts, text, texts
from hydrosize.codesign.chain import ChainResult, Steps
from hydrosize.codesign.result import CodesignResult
from hydrosize.verify.artefact import fill_verification, read_verification

__all__ = ["fill_codesign", "read_codesign"]


def fill_codesign(f, result: CodesignResult):
    """The whole ``codesign.h5`` layout.

    Parameters
    ----------
    f : h5py.File
        The artefact, open for writing.
    result : CodesignResult
        The chains to write.
    """
    f.attrs.update({"objective_label": result.objective_label, "objective_unit": result.objective_unit,
                    "wall_time_s": float(result.wall_time_s)})
    put_texts(f, "chains", [c.name for c in result.chains])
    for chain in result.chains:
        group = f.create_group(chain.name)
        group.attrs.update({"evaluations": int(chain.evaluations), "wall_time_s": float(chain.wall_time_s)})
        put_texts(group, "parameter_names", list(chain.parameters))
        put_dataset(group, "parameter_values", np.array(list(chain.parameters.values()), dtype=float), "SI, per parameter")
        put_texts(group, "controllers", chain.controllers)
        put_texts(group, "steps", chain.steps)
        group.attrs["steps_wall_time_s"] = np.array(chain.steps.wall_times_s(), dtype=float)
        put_dataset(group, "scores", chain.scores, result.objective_unit,
                    description="each verify point's closed-loop score, (directions, loads, speeds)")
        fill_verification(group.create_group("verify"), chain.verification)


def read_codesign(f, spec) -> CodesignResult:
    """Read ``codesign.h5`` (opened and checked) back.

    Parameters
    ----------
    f : h5py.File
        The ``codesign.h5`` artefact, open for reading.
    spec : CaseSpec
        The resolved spec the artefact stores (each chain's verify grid is read with it).
    """
    chains = []
    for name in texts(f["chains"]):
        group = f[name]
        parameters = dict(zip(texts(group["parameter_names"]), map(float, group["parameter_values"][()])))
        steps = Steps(texts(group["steps"]))
        steps.seconds = {i: float(t) for i, t in enumerate(group.attrs["steps_wall_time_s"]) if np.isfinite(t)}
        chains.append(ChainResult(name, parameters, texts(group["controllers"]),
                                  read_verification(group["verify"], spec), group["scores"][()],
                                  int(group.attrs["evaluations"]), steps,
                                  float(group.attrs["wall_time_s"])))
    return CodesignResult(chains, text(f.attrs["objective_label"]), text(f.attrs["objective_unit"]),
                          float(f.attrs["wall_time_s"]), spec)
