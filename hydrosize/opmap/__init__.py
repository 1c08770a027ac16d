"""The operating map: where over load × velocity the open-loop circuit
oscillates (the POCV switching regions of section 6.3).

Every point holds a constant pump command from rest: ``u = v_ref A / k_pmp``
with ``A`` the area the pump feeds (``A_a`` extending, ``A_b`` retracting;
the charge circuit makes up or takes the difference), plus the pump's dead
band, compensated. After a settling time the map takes, over a holding
window, the velocity-oscillation amplitude (``sqrt(2)`` times the RMS of the
velocity about a quadratic trend: the amplitude of a sinusoid), the RMS jerk
and the mean velocity. A point oscillates when the amplitude exceeds
``oscillation_fraction`` of ``|v_ref|``.

Not a per-case stage: :func:`map_operating_points` maps several circuits
over one grid into :class:`OperatingMaps` (artefact ``operating_map.h5``,
one figure); :func:`operating_map` maps one.
"""
from hydrosize.opmap.result import OperatingMap, OperatingMaps
from hydrosize.opmap.run import (DEFAULT_LOADS_KG, DEFAULT_VELOCITIES_M_S, map_operating_points, operating_map,
                                 point_spec)

__all__ = ["DEFAULT_LOADS_KG", "DEFAULT_VELOCITIES_M_S", "OperatingMap", "OperatingMaps", "map_operating_points",
           "operating_map", "point_spec"]
