"""The result of ``simulate``: time histories of one run, with its spec."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hydrosize.artefacts import StageResult

__all__ = ["SERIES_UNITS", "SimulationResult", "VALVE_NAMES"]

# Saved series and their units, in artefact order.
SERIES_UNITS = {
    "t": "s", "u": "V", "x": "m", "v": "m/s", "a": "m/s^2", "jerk": "m/s^3",
    "p_A": "Pa", "p_B": "Pa", "p_a": "Pa", "p_b": "Pa", "Q_pump": "m^3/s",
    "Q_charge": "m^3/s", "F_load": "N", "quadrant": "1",
}
# The valves whose opening area a run saves, by configuration, in artefact order.
VALVE_NAMES = {
    1: ("pocv_a", "pocv_b", "relief_a", "relief_b"),
    2: ("pocv_a", "pocv_b", "cbv_a_pilot", "cbv_a_check", "cbv_b_pilot", "cbv_b_check", "relief_a", "relief_b"),
}


@dataclass(eq=False)
class SimulationResult(StageResult):
    """Time histories of one run (SI units), sampled at the output rate.

    ``p_A``/``p_B`` are the actuator chambers, ``p_a``/``p_b`` the pump
    ports, ``Q_pump`` the net flow out of port a, ``Q_charge`` the net flow
    drawn from the charge circuit, ``valves`` the opening area of each
    valve (m^2), ``quadrant`` 1-4 (section 4) or 0 at rest; ``spec`` the
    resolved case spec that ran.

    Attributes
    ----------
    t : ndarray
        Time, s.
    u : ndarray
        Pump command, V.
    x, v, a, jerk : ndarray
        Piston position from mid-stroke (m), velocity (m/s), acceleration (m/s^2), jerk (m/s^3).
    p_A, p_B : ndarray
        Cap- and rod-side chamber pressures, Pa (gauge).
    p_a, p_b : ndarray
        Pump port pressures, Pa.
    Q_pump, Q_charge : ndarray
        Net flow out of pump port a, and drawn from the charge circuit, m^3/s.
    F_load : ndarray
        External load, N (positive opposes extension).
    quadrant : ndarray of int8
        Operating quadrant, 1-4, 0 at rest.
    valves : dict
        Valve name -> opening area, m^2.
    configuration : int
        1 (POCVs) or 2 (counterbalance valves).
    rms_jerk : float
        RMS jerk, m/s^3 (eq. 5.4).
    wall_time_s : float
        The kernel's wall time, s.
    spec : CaseSpec
        The resolved spec that ran.
    """

    KIND = "simulation"
    LAYOUT = ("hydrosize.simulation.artefact:fill_simulation", "hydrosize.simulation.artefact:read_simulation")
    # A run that completed is finite everywhere (a diverged one raises, it is never written).
    FINITE = (*SERIES_UNITS, "valves/*")
    FIGURES = {"": "hydrosize.simulation.plots:simulation_figure"}

    t: np.ndarray
    u: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    jerk: np.ndarray
    p_A: np.ndarray
    p_B: np.ndarray
    p_a: np.ndarray
    p_b: np.ndarray
    Q_pump: np.ndarray
    Q_charge: np.ndarray
    F_load: np.ndarray
    quadrant: np.ndarray
    valves: dict = field(default_factory=dict)
    configuration: int = 1
    rms_jerk: float = float("nan")
    wall_time_s: float = float("nan")
    spec: Optional[object] = None

    def series(self) -> dict:
        """The saved series by name, in :data:`SERIES_UNITS` order."""
        return {name: getattr(self, name) for name in SERIES_UNITS}

    def summary(self) -> list:
        """Console lines: RMS jerk and speed."""
        simulated = float(self.t[-1])
        return [f"RMS jerk {self.rms_jerk:.4g} m/s^3; {simulated:g} s simulated in {self.wall_time_s:.3g} s "
                f"({simulated / self.wall_time_s:.0f}x real time)"]

    def metrics(self) -> dict:
        """RMS jerk, RMS and peak velocity, peak pressure."""
        return {"rms_jerk_m_s3": self.rms_jerk, "rms_velocity_m_s": float(np.sqrt(np.mean(self.v ** 2))),
                "max_abs_velocity_m_s": float(np.max(np.abs(self.v))),
                "max_pressure_pa": float(max(self.p_A.max(), self.p_B.max()))}

