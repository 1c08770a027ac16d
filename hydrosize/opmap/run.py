"""Map circuits over load × velocity: each point a constant pump command
from rest, simulated open loop, measured over a holding window."""
from __future__ import annotations

import numpy as np

from hydrosize.errors import SimulationDiverged, UserError
from hydrosize.opmap.result import OperatingMap, OperatingMaps
from hydrosize.specs import CaseSpec, as_loaded_case

__all__ = ["DEFAULT_LOADS_KG", "DEFAULT_VELOCITIES_M_S", "STEP_START_S", "map_operating_points",
           "operating_map", "point_spec"]

DEFAULT_LOADS_KG = (0.0, 41.0, 122.0, 245.0, 368.0)
DEFAULT_VELOCITIES_M_S = (-0.045, -0.03, -0.015, 0.015, 0.03, 0.045)
# When each point's step command starts, s.
STEP_START_S = 0.2


def point_spec(spec: CaseSpec, mass_kg: float, velocity_m_s: float, settle_s: float, hold_s: float) -> CaseSpec:
    """The case holding ``velocity_m_s`` open loop at ``mass_kg`` (a step command).

    Parameters
    ----------
    spec : CaseSpec
        The circuit.
    mass_kg : float
        Attached mass, kg.
    velocity_m_s : float
        Reference velocity, m/s (negative: retraction).
    settle_s, hold_s : float
        Time after the step before the window, and the window's length, s.

    Returns
    -------
    CaseSpec
        Its signal a step of ``v_ref A / k_pmp`` with the pump's dead band
        compensated, its optimize section dropped.

    Raises
    ------
    UserError
        The velocity needs more than the pump's ±10 V.
    """
    circuit = spec.circuit
    # The pump feeds the cap side extending and the rod side retracting.
    area = circuit.actuator.cap_area_m2 if velocity_m_s > 0 else circuit.actuator.rod_side_area_m2
    volts = velocity_m_s * area / circuit.pump.flow_gain_m3_s_per_v
    if abs(volts) > 10:
        raise UserError(f"velocity {velocity_m_s:g} m/s needs {volts:.3g} V, beyond the pump's ±10 V")
    data = spec.model_dump(mode="json")
    data["load"]["attached_mass_kg"] = float(mass_kg)
    data["signal"] = {"kind": "step", "amplitude_v": float(volts), "start_s": STEP_START_S,
                      "duration_s": STEP_START_S + settle_s + hold_s,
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


def _run_point(task):
    """One point in a worker: its window's (amplitude m/s, RMS jerk m/s^3,
    mean velocity m/s), or None if it diverged (only three numbers travel back)."""
    from hydrosize.simulation import simulate

    spec, window_start_s = task
    try:
        return _window_metrics(simulate(spec), window_start_s)
    except SimulationDiverged:
        return None


def operating_map(case, loads_kg=DEFAULT_LOADS_KG, velocities_m_s=DEFAULT_VELOCITIES_M_S, *, settle_s=1.5,
                  hold_s=3.0, oscillation_fraction=0.05, executor=None) -> OperatingMap:
    """Map one circuit over load × velocity.

    Parameters
    ----------
    case : LoadedCase or CaseSpec
        The circuit (its signal and optimize section are replaced).
    loads_kg, velocities_m_s : sequence of float
        The grid: attached masses (kg, >= 0), velocities (m/s, non-zero;
        positive extending, negative retracting).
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

    Raises
    ------
    UserError
        A negative load, a zero velocity, or one beyond the pump's ±10 V.
    """
    from hydrosize.executors import SerialExecutor

    case = as_loaded_case(case)
    spec = case.spec
    loads = np.asarray(loads_kg, dtype=float)
    velocities = np.asarray(velocities_m_s, dtype=float)
    if np.any(loads < 0) or np.any(velocities == 0):
        raise UserError("operating map: loads_kg must be >= 0 kg and velocities_m_s non-zero")
    window_start_s = STEP_START_S + settle_s
    tasks = [(point_spec(spec, m, v, settle_s, hold_s), window_start_s) for m in loads for v in velocities]
    results = (executor or SerialExecutor()).map(_run_point, tasks)
    shape = (loads.size, velocities.size)
    oscillation, jerk, mean = (np.full(shape, np.nan) for _ in range(3))
    failed = np.zeros(shape, dtype=bool)
    for index, window in enumerate(results):
        i, j = divmod(index, velocities.size)
        if window is None:
            failed[i, j] = True
        else:
            oscillation[i, j], jerk[i, j], mean[i, j] = window
    return OperatingMap(case.name, spec.circuit.configuration, loads, velocities, oscillation, jerk, mean,
                        oscillation_fraction, failed, spec)


def map_operating_points(cases, loads_kg=DEFAULT_LOADS_KG, velocities_m_s=DEFAULT_VELOCITIES_M_S, *,
                         settle_s=1.5, hold_s=3.0, oscillation_fraction=0.05, executor=None) -> OperatingMaps:
    """Map several circuits over one grid (``hydrosize operating-map``).

    Parameters
    ----------
    cases : sequence of LoadedCase or CaseSpec
        One per circuit; each needs its own name (the map's group in the artefact).
    loads_kg, velocities_m_s, settle_s, hold_s, oscillation_fraction, executor
        As :func:`operating_map`.

    Returns
    -------
    OperatingMaps
        ``write(path)`` gives ``operating_map.h5``.

    Raises
    ------
    UserError
        Two cases of the same name, or a grid :func:`operating_map` refuses.
    """
    cases = [as_loaded_case(case) for case in cases]
    for case in cases:
        case.section("circuit", "operating-map", "docs/sweep.md")
    names = [case.name for case in cases]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise UserError(f"operating map: two circuits are called {repeated[0]!r}; give each spec its own name")
    return OperatingMaps([operating_map(case, loads_kg, velocities_m_s, settle_s=settle_s, hold_s=hold_s,
                                        oscillation_fraction=oscillation_fraction, executor=executor)
                          for case in cases])
