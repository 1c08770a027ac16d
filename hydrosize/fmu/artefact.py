"""The export's layout (``kind="fmu"``), kept inside the FMU as ``resources/hydrosize_case/export.h5``:
``check/t`` and ``check/<channel>/{reference,cosimulated}`` (``simulate``'s and the FMU's own
co-simulation's series), each channel's ``relative_rms``; the FMU's parameter paths, outputs and
``interface`` (every variable in value-reference order)."""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, put_texts, texts
from hydrosize.fmu.result import CHANNELS, FmuExport

__all__ = ["fill_export", "read_export"]


def fill_export(f, result):
    """The whole layout.

    Parameters
    ----------
    f : h5py.File
        Open for writing.
    result : FmuExport
    """
    check = f.create_group("check")
    check.attrs["description"] = ("simulate's series against the FMU's co-simulation, a case's step at a time "
                                  "on the case's command and its rate")
    put_dataset(check, "t", result.t, "s", compress=True)
    for name, unit in CHANNELS.items():
        group = check.create_group(name)
        put_dataset(group, "reference", result.reference[name], unit, compress=True)
        put_dataset(group, "cosimulated", result.cosimulated[name], unit, compress=True)
        group.attrs["relative_rms"] = result.relative_rms[name]
    put_texts(f, "parameters", result.parameters)
    put_texts(f, "outputs", result.outputs)
    put_texts(f, "interface", result.interface)
    f.attrs["cosimulation_wall_time_s"] = result.cosimulation_wall_time_s
    f.attrs["simulate_wall_time_s"] = result.simulate_wall_time_s


def read_export(f, spec) -> FmuExport:
    """The export back from its layout (the archive is the reader's to add).

    Parameters
    ----------
    f : h5py.File
        Open, checked.
    spec : CaseSpec
        The resolved spec it was made from.
    """
    check = f["check"]
    t = np.asarray(check["t"])
    reference, cosimulated, relative = {}, {}, {}
    for name in CHANNELS:
        reference[name] = np.asarray(check[name]["reference"])
        cosimulated[name] = np.asarray(check[name]["cosimulated"])
        if reference[name].shape != t.shape or cosimulated[name].shape != t.shape:
            raise ValueError(f"check/{name} is not one number per sample of check/t {t.shape}")
        relative[name] = float(check[name].attrs["relative_rms"])
    return FmuExport(t=t, reference=reference, cosimulated=cosimulated, relative_rms=relative,
                     parameters=texts(f["parameters"]), outputs=texts(f["outputs"]), interface=texts(f["interface"]),
                     cosimulation_wall_time_s=float(f.attrs["cosimulation_wall_time_s"]),
                     simulate_wall_time_s=float(f.attrs["simulate_wall_time_s"]), spec=spec)
