"""The ``operating_map.h5`` layout (``kind="operating_map"``).

The root's ``spec_yaml`` holds every circuit's spec, one YAML document each;
``maps`` names the circuits' groups in order. One group per circuit (its
case name) with attributes ``configuration``, ``oscillation_fraction`` and
``spec_yaml`` (its own spec), and the datasets ``loads_kg``,
``velocities_m_s`` and, indexed ``[load, velocity]``, ``oscillation_m_s``,
``rms_jerk_m_s3``, ``mean_velocity_m_s``, ``oscillates``, ``failed``.
"""
from __future__ import annotations

import numpy as np

from hydrosize.artefacts import put_dataset, spec_from_yaml, text, texts
from hydrosize.opmap.result import OperatingMap, OperatingMaps

__all__ = ["DATASETS", "METHOD", "fill_operating_maps", "read_operating_maps"]

METHOD = ("open loop: constant command u = v_ref A / k_pmp from rest (A_a extending, A_b retracting); "
          "oscillation = sqrt(2) x RMS of v about a quadratic trend over the holding window")
# Each map's datasets and their units (``oscillates`` is derived, stored for other readers).
DATASETS = {"loads_kg": "kg", "velocities_m_s": "m/s", "oscillation_m_s": "m/s", "rms_jerk_m_s3": "m/s^3",
            "mean_velocity_m_s": "m/s", "oscillates": "1", "failed": "1"}


def fill_operating_maps(f, result: OperatingMaps):
    """The whole ``operating_map.h5`` layout.

    Parameters
    ----------
    f : h5py.File
        The artefact open for writing, its provenance attributes already set.
    result : OperatingMaps
        The maps to write, one group per circuit in their order.
    """
    f.attrs["method"] = METHOD
    # Groups list alphabetically: keep the circuits' order.
    f.attrs["maps"] = [m.name for m in result.maps]
    for operating_map in result.maps:
        g = f.create_group(operating_map.name)
        g.attrs["configuration"] = operating_map.configuration
        g.attrs["oscillation_fraction"] = operating_map.oscillation_fraction
        g.attrs["spec_yaml"] = operating_map.spec.to_yaml()
        for name, unit in DATASETS.items():
            put_dataset(g, name, getattr(operating_map, name), unit)


def _group_spec(group):
    return spec_from_yaml(text(group.attrs["spec_yaml"]), f"{group.file.filename} ({group.name}/spec_yaml)")


def read_operating_maps(f, spec=None) -> OperatingMaps:
    """Read ``operating_map.h5`` (opened and checked) back; each map carries its own spec (``spec`` unused).

    Parameters
    ----------
    f : h5py.File
        An ``operating_map`` artefact, open for reading and checked (kind and schema version).
    spec : object, optional
        Unused: accepted for the ``read(f, spec)`` shape every layout shares
        (each map's spec is read from its group's ``spec_yaml``).
    """
    maps = []
    for name in texts(f.attrs["maps"]):
        g = f[name]
        arrays = {key: np.asarray(g[key]) for key in DATASETS if key != "oscillates"}
        maps.append(OperatingMap(name=name, configuration=int(g.attrs["configuration"]),
                                 oscillation_fraction=float(g.attrs["oscillation_fraction"]), spec=_group_spec(g),
                                 **arrays))
    return OperatingMaps(maps)
