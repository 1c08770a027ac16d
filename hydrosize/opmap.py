"""The operating map: where over load × velocity the open-loop circuit
oscillates (the POCV switching regions of section 6.3).

Every point holds a constant pump command from rest: ``u = v_ref A / k_pmp``
with ``A`` the area the pump feeds (``A_a`` extending, ``A_b`` retracting;
the charge circuit makes up or takes the difference), plus the pump's dead
band, compensated. After a settling time the
map takes, over a holding window, the velocity-oscillation amplitude
(``sqrt(2)`` times the RMS of the velocity about a quadratic trend: the
amplitude of a sinusoid), the RMS jerk and the mean velocity. A point oscillates
when the amplitude exceeds ``oscillation_fraction`` of ``|v_ref|``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrosize.errors import UserError
from hydrosize.specs import CaseSpec, LoadedCase

DEFAULT_LOADS_KG = (0.0, 41.0, 122.0, 245.0, 368.0)
DEFAULT_VELOCITIES_M_S = (-0.045, -0.03, -0.015, 0.015, 0.03, 0.045)


@dataclass
class OperatingMap:
    """One circuit's map: arrays indexed ``[load, velocity]`` (SI units)."""

    name: str
    configuration: int
    loads_kg: np.ndarray
    velocities_m_s: np.ndarray
    oscillation_m_s: np.ndarray
    rms_jerk_m_s3: np.ndarray
    mean_velocity_m_s: np.ndarray
    oscillation_fraction: float
    failed: np.ndarray = field(default=None)

    @property
    def oscillates(self) -> np.ndarray:
        """True where the oscillation amplitude exceeds the fraction of |v_ref|."""
        return self.oscillation_m_s > self.oscillation_fraction * np.abs(self.velocities_m_s)[None, :]


def point_spec(spec: CaseSpec, mass_kg: float, velocity_m_s: float, settle_s: float, hold_s: float) -> CaseSpec:
    """The case holding ``velocity_m_s`` open loop at ``mass_kg`` (a step command)."""
    circuit = spec.circuit
    # The pump feeds the cap side extending and the rod side retracting.
    area = circuit.actuator.cap_area_m2 if velocity_m_s > 0 else circuit.actuator.rod_side_area_m2
    volts = velocity_m_s * area / circuit.pump.flow_gain_m3_s_per_v
    if abs(volts) > 10:
        raise UserError(f"velocity {velocity_m_s:g} m/s needs {volts:.3g} V, beyond the pump's ±10 V")
    data = spec.model_dump(mode="json")
    data["load"]["attached_mass_kg"] = float(mass_kg)
    data["signal"] = {"kind": "step", "amplitude_v": float(volts), "start_s": 0.2,
                      "duration_s": 0.2 + settle_s + hold_s,
                      "dead_band_compensation_v": circuit.pump.input_dead_band_v}
    data["optimize"] = None
    return CaseSpec.model_validate(data)


def _window_metrics(result, start_s):
    inside = result.t >= start_s
    t, v = result.t[inside], result.v[inside]
    # The arm's load changes with position, so the mean speed drifts over
    # the window: take the oscillation about a quadratic trend.
    trend = np.polyval(np.polyfit(t - t[0], v, 2), t - t[0])
    amplitude = np.sqrt(2.0) * float(np.std(v - trend))
    return amplitude, float(np.sqrt(np.mean(result.jerk[inside] ** 2))), float(v.mean())


def operating_map(case, loads_kg=DEFAULT_LOADS_KG, velocities_m_s=DEFAULT_VELOCITIES_M_S, *, settle_s=1.5,
                  hold_s=3.0, oscillation_fraction=0.05, executor=None) -> OperatingMap:
    """Map one circuit over load × velocity.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The circuit (its signal and optimize section are replaced).
    loads_kg, velocities_m_s : sequence of float
        The grid; velocities positive extending, negative retracting.
    settle_s, hold_s : float
        Time after the step before the window, and the window's length, s.
    oscillation_fraction : float
        Threshold of :attr:`OperatingMap.oscillates`.
    executor : executor, optional
        From :func:`hydrosize.executors.make_executor`; default serial.

    Returns
    -------
    OperatingMap
        A point whose simulation diverged is NaN and marked in ``failed``.
    """
    from hydrosize.executors import SerialExecutor
    from hydrosize.sweep import run_point

    if isinstance(case, LoadedCase):
        spec, name, base_dir = case.spec, case.name, str(case.base_dir)
    else:
        spec, name, base_dir = case, case.name or "case", None
    loads = np.asarray(loads_kg, dtype=float)
    velocities = np.asarray(velocities_m_s, dtype=float)
    specs = [point_spec(spec, m, v, settle_s, hold_s) for m in loads for v in velocities]
    executor = executor or SerialExecutor()
    results = executor.map(run_point, [("simulate", s, base_dir) for s in specs])
    shape = (loads.size, velocities.size)
    oscillation, jerk, mean = (np.full(shape, np.nan) for _ in range(3))
    failed = np.zeros(shape, dtype=bool)
    for index, (status, payload, _) in enumerate(results):
        i, j = divmod(index, velocities.size)
        if status == "ok":
            oscillation[i, j], jerk[i, j], mean[i, j] = _window_metrics(payload, 0.2 + settle_s)
        else:
            failed[i, j] = True
    return OperatingMap(name, spec.circuit.configuration, loads, velocities, oscillation, jerk, mean,
                        oscillation_fraction, failed)
