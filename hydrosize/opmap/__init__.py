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
from hydrosize.lazy import exports

# Imported when first used: importing the package loads none of them (numba, h5py).
__getattr__, __dir__, __all__ = exports(__name__, {
    "DEFAULT_LOADS_KG": ".run",
    "DEFAULT_VELOCITIES_M_S": ".run",
    "OperatingMap": ".result",
    "OperatingMaps": ".result",
    "map_operating_points": ".run",
    "operating_map": ".run",
    "point_spec": ".run",
})
