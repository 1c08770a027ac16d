"""The thesis rig: its findings checked on the model, and the stated search
that calibrated the default parameter set (``configs/thesis_rig/``).

Each finding is a function of a parameter set (and optional overrides) that
runs the model as the thesis ran the rig and returns a :class:`Finding`:
what the thesis reports, what the model gives, and whether they agree.
:func:`search` runs the stages of ``configs/thesis_rig/search.yaml`` in turn;
``make thesis-rig`` reruns it and compares its choice with the shipped set.

>>> from hydrosize.thesis_rig import pump_flow_limit
>>> pump_flow_limit().reproduced
True
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import yaml

from hydrosize.specs.parameter_sets import DEFAULT_PARAMETER_SET, PARAMETER_SETS
from hydrosize.sim.metrics import oscillation_cycles, overlap_time_s

__all__ = ["CANCELLING_RELATIVE_DISTANCE", "case", "cbv_baseline_near_optimal",
           "cbv_published_optimum", "cbv_retraction_cycles", "DYNAMICS_FINDINGS", "DYNAMICS_GRID",
           "dynamics_sweep_line", "FIGURE_5_14_HIGH_LOAD", "FIGURE_5_16_LOW_LOAD",
           "FIGURE_5_6_LEAST_CUT", "FIGURE_5_6_PILOT_RATIOS", "FIGURE_5_7_LOW_LOAD_RMS_JERK", "FIGURE_5_9_MOST_OVERLAP_S", "Finding", "FINDINGS", "fitted_poles", "identified_family",
           "IDENTIFY_AMPLITUDES_V", "IDENTIFY_LOADS_KG", "LOW_LOAD_JERK_FACTOR", "jerk_share_after_starts", "main",
           "pocv_dynamics", "pocv_low_load_jerk", "pocv_low_load_vibration", "pocv_pilot_ratio_cycles",
           "pocv_table52_overlap", "pocv_zero_load_drift", "pump_flow_limit", "search",
           "SECTION_5_4_2_HIGH_LOAD_RATIO", "shipped_differences", "SLOW_POLE_RAD_S", "StageOutcome",
           "TABLE_5_2_HIGH_LOAD", "TABLE_6_2_FASTEST_POLE_RAD_S", "table_6_coefficients",
           "TABLE_6_RANGES", "TABLE_6_WIDENING", "TABLE_B1_RANGE", "VALVE_ROWS", "valve_dynamics_sweep"]

# Table 5.2's high-load set and Fig. 5.6's pilot ratios (configuration 1, 245 kg).
TABLE_5_2_HIGH_LOAD = {
    "pocv_a.pilot_ratio": 4.6, "pocv_b.pilot_ratio": 4.2,
    "pocv_a.cracking_pressure_pa": 0.39e5, "pocv_b.cracking_pressure_pa": 0.31e5,
    "pocv_a.full_open_pressure_pa": 9.32e5, "pocv_b.full_open_pressure_pa": 5.69e5,
    "pocv_a.max_area_m2": 0.31e-4, "pocv_b.max_area_m2": 0.27e-4,
    "pocv_a.area_gain_m2_per_pa": 3.42e-10, "pocv_b.area_gain_m2_per_pa": 3.35e-10}
FIGURE_5_6_PILOT_RATIOS = {"pocv_a.pilot_ratio": 4.99, "pocv_b.pilot_ratio": 3.65}
# Issue 27's bars for the thesis's 41 % cut (17 -> 10) and for Fig. 5.9's "no overlap".
FIGURE_5_6_LEAST_CUT = 0.30
FIGURE_5_9_MOST_OVERLAP_S = 0.02
# Configuration 1's simulated RMS jerk before optimisation, read off the jerk plots: ~80-110 m/s^3 at
# 41 kg (Fig. 5.7) against ~145-190 at 245 kg (Fig. 5.5); issue 27 asks for 41 kg within a factor of
# 2 of the thesis's and below the 245 kg value.
FIGURE_5_7_LOW_LOAD_RMS_JERK = (80.0, 110.0)
LOW_LOAD_JERK_FACTOR = 2.0
# Section 5.4.2's 4-parameter optima of configuration 2 (Figs. 5.14 and 5.16; Table 5.3 is the
# 2-parameter screw search in [1.5, 5] turns, 2.01/1.53 at 245 kg) and the objectives it prints:
# 100.1 at 245 kg and 93.49 at 41 kg, against 106.68 for the screw search that returns the baseline.
FIGURE_5_14_HIGH_LOAD = {"cbv_a.pilot_ratio": 1.04, "cbv_b.pilot_ratio": 0.80,
                         "cbv_a.screw_turns": 2.07, "cbv_b.screw_turns": 0.99}
FIGURE_5_16_LOW_LOAD = {"cbv_a.pilot_ratio": 1.9, "cbv_b.pilot_ratio": 1.02,
                        "cbv_a.screw_turns": 1.5, "cbv_b.screw_turns": 1.2}
SECTION_5_4_2_HIGH_LOAD_RATIO = 100.1 / 106.68
# Tables 6.1/6.2: the printed range of each coefficient of the identified 1/2 families,
# (b1 s + b0)/(s^2 + a1 s + a0), over the 12 runs of each configuration.
TABLE_6_RANGES = {
    1: {"b1": (0.11748, 0.41138), "b0": (0.0014723, 1.2564), "a1": (3.56, 14.39), "a0": (0.3638, 47.45)},
    2: {"b1": (0.010828, 0.137649), "b0": (0.070368, 0.873781), "a1": (3.73427, 8.48604), "a0": (2.46266, 32.9731)},
}
TABLE_B1_RANGE = {c: ranges["b1"] for c, ranges in TABLE_6_RANGES.items()}
# Issue 27's bar: each end of a printed range moved out by a quarter of its value (the coefficients
# span decades, so a share of the width would put most lower ends below zero), and no configuration 2
# pole faster than Table 6.2's largest a1.
TABLE_6_WIDENING = 0.25
TABLE_6_2_FASTEST_POLE_RAD_S = 8.5
IDENTIFY_LOADS_KG = (0, 122, 245, 368)
IDENTIFY_AMPLITUDES_V = (1.18, 2.68, 4.18)
SLOW_POLE_RAD_S = 15.0
# A fitted pole this close (relative) to a fitted zero cancels it: not a pole the band sees.
CANCELLING_RELATIVE_DISTANCE = 0.1


@dataclass
class Finding:
    """One thesis finding on the model.

    Attributes
    ----------
    name : str
        The finding's name (a key of :data:`FINDINGS`).
    thesis : str
        What the thesis reports.
    model : str
        What the model gives.
    reproduced : bool
        Whether the model agrees with the thesis.
    values : dict
        The numbers behind the verdict, by name.
    """

    name: str
    thesis: str
    model: str
    reproduced: bool
    values: dict = field(default_factory=dict)

    def line(self) -> str:
        return f"{'yes' if self.reproduced else 'NO '}  {self.name}: thesis {self.thesis}; model {self.model}"


def case(configuration: int, mass_kg: float, parameter_set: str = DEFAULT_PARAMETER_SET,
         overrides: Optional[dict] = None, signal: Optional[dict] = None, **sections):
    """The case spec of the rig: ``configuration`` at ``mass_kg``, the multistep
    command unless ``signal`` says otherwise; ``overrides`` maps dotted paths
    from the spec's root (``circuit.pump.time_constant_s``) to values.

    Parameters
    ----------
    configuration : {1, 2}
        The circuit's configuration.
    mass_kg : float
        The attached mass, kg.
    parameter_set : str, optional
        The parameter set; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths -> values, set after the rest; configuration 1 skips its CBVs' (it has none,
        and the stated search holds both circuits' values).
    signal : dict, optional
        The ``signal`` section; default ``{"kind": "multistep"}``.
    **sections
        Further sections of the spec, each as a dict (``optimize=``, ``identify=``).
    """
    from hydrosize.specs.case import CaseSpec
    from hydrosize.specs.params import set_value

    data = {"parameter_set": parameter_set, "circuit": {"configuration": configuration},
            "load": {"attached_mass_kg": float(mass_kg)},
            "signal": signal or {"kind": "multistep"}, **sections}
    for path, value in (overrides or {}).items():
        if configuration == 1 and path.startswith(("circuit.cbv_a.", "circuit.cbv_b.")):
            continue      # the search holds configuration 2's valves too; configuration 1 has none
        set_value(data, path, value)
    return CaseSpec.model_validate(data)


def _circuit(values: dict) -> dict:
    return {f"circuit.{k}": v for k, v in values.items()}


def _simulate(*args, **kwargs):
    from hydrosize.simulation.run import simulate

    return simulate(case(*args, **kwargs))


def _cycles(result, direction=-1) -> int:
    return oscillation_cycles(result.t, result.v, result.u, direction)


def cbv_baseline_near_optimal(parameter_set=DEFAULT_PARAMETER_SET, overrides=None, max_evals=None,
                              workers=2) -> Finding:
    """Section 5.4.2: configuration 2's 4-parameter MNM at 245 kg ends within a few per cent of the baseline.

    The thesis's ends at 100.1 m/s^3 (Fig. 5.14: pilot ratios 1.04/0.80, 2.07/0.99 turns) against
    106.68 for its screw search, which returns the baseline's 2.01/1.53 turns (Table 5.3): ratio 0.94.
    Reproduced where the model's search ends at a ratio of at least 0.9.

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    max_evals : int, optional
        The MNM search's evaluation budget; default none: the 15 local runs of ``hydrosize optimize
        configs/cbv_high_load.yaml``, the budget a user runs.
    workers : int, optional
        Processes for the search's batches; default 2.
    """
    from hydrosize.optimize import size_valves

    budget = {} if max_evals is None else {"max_evals": max_evals}
    spec = case(2, 245, parameter_set, overrides, optimize={"method": "mnm", **budget})
    sized = size_valves(spec, workers=workers)
    ratio = sized.best_objective / sized.baseline_objective
    x = ", ".join(f"{name} {value:.3g}" for name, value in sized.best_parameters.items())
    return Finding("cbv_baseline_near_optimal", "4-parameter MNM ends at 100.1 against 106.68 at the "
                   "baseline's screws (ratio 0.94)",
                   f"RMS jerk {sized.baseline_objective:.3g} -> {sized.best_objective:.3g} m/s^3 "
                   f"(ratio {ratio:.2f}) in {sized.result.nfev} evaluations, at {x}",
                   ratio >= 0.9, {"baseline": sized.baseline_objective, "best": sized.best_objective,
                                  "ratio": ratio, "best_parameters": sized.best_parameters})


def cbv_published_optimum(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Section 5.4.2, Fig. 5.14: the 4-parameter optimum at 245 kg beats the baseline by a few per cent.

    The thesis prints 100.1 m/s^3 for it against 106.68 for the screw search that returns the baseline
    (ratio :data:`SECTION_5_4_2_HIGH_LOAD_RATIO`, 0.94). Reproduced where Fig. 5.14's set, run on the
    model, is below the baseline by no more than twice the thesis's margin (ratio 0.88-1).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    before = _simulate(2, 245, parameter_set, overrides)
    after = _simulate(2, 245, parameter_set, {**(overrides or {}), **_circuit(FIGURE_5_14_HIGH_LOAD)})
    ratio = after.rms_jerk / before.rms_jerk
    margin = 1.0 - SECTION_5_4_2_HIGH_LOAD_RATIO
    return Finding("cbv_published_optimum", f"Fig. 5.14's set: RMS jerk 100.1 against 106.68 "
                   f"(ratio {SECTION_5_4_2_HIGH_LOAD_RATIO:.2f})",
                   f"RMS jerk {before.rms_jerk:.3g} -> {after.rms_jerk:.3g} m/s^3 (ratio {ratio:.2f})",
                   1.0 - 2.0 * margin <= ratio < 1.0,
                   {"baseline": before.rms_jerk, "published": after.rms_jerk, "ratio": ratio})


def jerk_share_after_starts(result, window_s=1.0) -> float:
    """Share of a run's squared jerk within ``window_s`` after each start of motion.

    A start is where the command leaves zero (the multistep's three: extend, retract, extend); where
    the share is near 1, the RMS jerk measures how the circuit breaks away, not how it moves.

    Parameters
    ----------
    result : SimulationResult
        The run (its ``t``, ``u`` and ``jerk``).
    window_s : float, optional
        How long after each start counts, s; default 1.
    """
    t, u, j2 = np.asarray(result.t), np.asarray(result.u), np.asarray(result.jerk) ** 2
    moving = np.abs(u) > 1e-9
    starts = t[1:][moving[1:] & ~moving[:-1]]
    near = np.zeros(t.shape, dtype=bool)
    for start in starts:
        near |= (t >= start) & (t < start + window_s)
    total = float(np.sum(j2))
    return float(np.sum(j2[near])) / total if total > 0 else 0.0


def cbv_retraction_cycles(parameter_set=DEFAULT_PARAMETER_SET, overrides=None, max_cycles=15) -> Finding:
    """Configuration 2's baseline at 245 kg: retraction oscillations (Fig. 5.13: a smooth retraction).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    max_cycles : int, optional
        The most retraction oscillations that still count as reproduced; default 15.
    """
    r = _simulate(2, 245, parameter_set, overrides)
    n = _cycles(r)
    return Finding("cbv_retraction_cycles", "baseline retracts without a limit cycle (Fig. 5.13)",
                   f"{n} retraction oscillations, RMS jerk {r.rms_jerk:.3g} m/s^3", n <= max_cycles,
                   {"cycles": n, "rms_jerk": r.rms_jerk})


def pocv_pilot_ratio_cycles(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Section 5.5.1, Fig. 5.6: pilot ratios 4.99/3.65 cut the retraction oscillations at 245 kg from 17 to 10.

    Reproduced where the cut is at least :data:`FIGURE_5_6_LEAST_CUT` (issue 27's bar).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    before = _simulate(1, 245, parameter_set, overrides)
    after = _simulate(1, 245, parameter_set, {**(overrides or {}), **_circuit(FIGURE_5_6_PILOT_RATIOS)})
    n0, n1 = _cycles(before), _cycles(after)
    return Finding("pocv_pilot_ratio_cycles", "17 -> 10 retraction oscillations (-41 %)",
                   f"{n0} -> {n1} ({(n1 - n0) / max(n0, 1):+.0%})", n1 <= (1 - FIGURE_5_6_LEAST_CUT) * n0,
                   {"before": n0, "after": n1})


def pocv_table52_overlap(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Fig. 5.9: Table 5.2's high-load set removes the POCVs' area overlap and the undesirable regions.

    Reproduced where less than :data:`FIGURE_5_9_MOST_OVERLAP_S` of overlap and no retraction
    oscillation are left (issue 27's bar).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    before = _simulate(1, 245, parameter_set, overrides)
    after = _simulate(1, 245, parameter_set, {**(overrides or {}), **_circuit(TABLE_5_2_HIGH_LOAD)})
    overlap = [overlap_time_s(r.t, r.valves["pocv_a"], r.valves["pocv_b"]) for r in (before, after)]
    cycles = [_cycles(r) for r in (before, after)]
    return Finding("pocv_table52_overlap", "no area overlap and no undesirable regions left (Fig. 5.9)",
                   f"overlap {overlap[0]:.2f} -> {overlap[1]:.2f} s, retraction oscillations "
                   f"{cycles[0]} -> {cycles[1]}, RMS jerk {before.rms_jerk:.3g} -> {after.rms_jerk:.3g} m/s^3",
                   overlap[1] < FIGURE_5_9_MOST_OVERLAP_S and cycles[1] == 0,
                   {"overlap_s": overlap, "cycles": cycles, "rms_jerk": [before.rms_jerk, after.rms_jerk]})


def pocv_low_load_vibration(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Sections 5.5 and 6.4: configuration 1 at low load vibrates retracting (RMS jerk ~80-110, simulated).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    runs = {m: _simulate(1, m, parameter_set, overrides) for m in (0, 41)}
    cycles = {m: _cycles(r) for m, r in runs.items()}
    jerk = {m: r.rms_jerk for m, r in runs.items()}
    return Finding("pocv_low_load_vibration", "vibration while retracting at 0 kg; RMS jerk ~80-110 at low load "
                   "against ~145-190 at 245 kg",
                   ", ".join(f"{m} kg: {cycles[m]} retraction oscillations, RMS jerk {jerk[m]:.3g}" for m in runs),
                   all(n > 0 for n in cycles.values()), {"cycles": cycles, "rms_jerk": jerk})


def pocv_low_load_jerk(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Figs. 5.5 and 5.7: configuration 1's RMS jerk at 41 kg (~80-110 m/s^3) is below its 245 kg value
    (~145-190), on the multistep before optimisation.

    Reproduced where the 41 kg value is within :data:`LOW_LOAD_JERK_FACTOR` of
    :data:`FIGURE_5_7_LOW_LOAD_RMS_JERK` and below the 245 kg value (issue 27's bar).

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    jerk = {m: _simulate(1, m, parameter_set, overrides).rms_jerk for m in (41, 245)}
    low, high = FIGURE_5_7_LOW_LOAD_RMS_JERK
    near = low / LOW_LOAD_JERK_FACTOR <= jerk[41] <= high * LOW_LOAD_JERK_FACTOR
    return Finding("pocv_low_load_jerk", "RMS jerk ~80-110 at 41 kg, below ~145-190 at 245 kg",
                   f"{jerk[41]:.3g} at 41 kg, {jerk[245]:.3g} at 245 kg", near and jerk[41] < jerk[245],
                   {"rms_jerk": jerk})


def pocv_zero_load_drift(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Section 6.2.1, Fig. 6.7: at 0 kg the bias force drives configuration 1 towards extension as the chirp's
    frequency rises: it retracts in the chirp's first third (low frequency), and in its last third (high
    frequency) it retracts less than a tenth of the time.

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    r = _simulate(1, 0, parameter_set, overrides, signal={"kind": "chirp", "amplitude_v": 1.18})
    late = r.t >= 0.5 * r.t[-1]
    drift_m = float(r.x[-1] - r.x[np.argmax(late)])
    thirds = np.array_split(r.v, 3)
    first, last = (float(np.mean(part < -1e-3)) for part in (thirds[0], thirds[-1]))
    return Finding("pocv_zero_load_drift", "drifts towards extension; retracts at low frequency, not at high",
                   f"drift {drift_m * 1e3:+.0f} mm over the second half; retracting {first:.0%} of the first "
                   f"third, {last:.0%} of the last", drift_m > 0 and first > 0.1 and last < 0.1,
                   {"drift_m": drift_m, "retracting_first_third": first, "retracting_last_third": last})


def fitted_poles(num, den) -> np.ndarray:
    """Poles of a fit that a zero does not cancel (within :data:`CANCELLING_RELATIVE_DISTANCE`).

    Parameters
    ----------
    num, den : array_like
        The fit's numerator and denominator coefficients, highest power of s first.
    """
    poles = np.roots(den)
    zeros = np.roots(num) if len(num) > 1 else np.array([])
    keep = [p for p in poles if not any(abs(p - z) <= CANCELLING_RELATIVE_DISTANCE * abs(p) for z in zeros)]
    return np.array(keep)


def table_6_coefficients(num, den) -> dict:
    """A fit's coefficients as Tables 6.1/6.2 print them: ``b1, b0, a1, a0`` with ``a2 = 1``.

    Parameters
    ----------
    num, den : array_like
        The 1/2 fit's numerator and denominator coefficients, highest power of s first.
    """
    num, den = np.asarray(num, dtype=float) / den[0], np.asarray(den, dtype=float) / den[0]
    return {"b1": float(num[0]) if num.size > 1 else 0.0, "b0": float(num[-1]),
            "a1": float(den[1]), "a0": float(den[2])}


def identified_family(configuration: int, parameter_set=DEFAULT_PARAMETER_SET, overrides=None,
                      workers=2) -> Finding:
    """Tables 6.1/6.2: the identified 1/2 family inside the printed ranges.

    Reproduced where every coefficient of the 12 fits lies in its printed range widened by
    :data:`TABLE_6_WIDENING` at each end and, for configuration 2, no pole is faster than
    :data:`TABLE_6_2_FASTEST_POLE_RAD_S` (issue 27's bar). ``values`` also hold the calibration's
    looser bar (``fast``: a pole no zero cancels at or above :data:`SLOW_POLE_RAD_S`; ``b1``, which
    it wants within a factor of 2 of Table 6.x's range; ``configs/thesis_rig/search.yaml``).

    Parameters
    ----------
    configuration : {1, 2}
        The circuit's configuration (and the table: 6.1 or 6.2).
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    workers : int, optional
        Processes for the identification's experiments; default 2.
    """
    from hydrosize.identify import identify_plants

    spec = case(configuration, 245, parameter_set, overrides,
                identify={"loads_kg": list(IDENTIFY_LOADS_KG), "amplitudes_v": list(IDENTIFY_AMPLITUDES_V),
                          "asymmetric": None, "workers": workers})
    result = identify_plants(spec)
    ranges = TABLE_6_RANGES[configuration]
    b1, fast, missing, outside, too_fast = [], [], [], {}, []
    for item in result.cases:
        if item.fit is None:
            missing.append(item.name)
            continue
        coefficients = table_6_coefficients(item.fit.num, item.fit.den)
        b1.append(coefficients["b1"])
        poles = fitted_poles(item.fit.num, item.fit.den)
        if poles.size and np.max(np.abs(poles)) >= SLOW_POLE_RAD_S:
            fast.append(item.name)
        out = [name for name, (low, high) in ranges.items()
               if not (1 - TABLE_6_WIDENING) * low <= coefficients[name] <= (1 + TABLE_6_WIDENING) * high]
        if out:
            outside[item.name] = out
        every_pole = np.roots(np.asarray(item.fit.den, dtype=float))
        if configuration == 2 and np.max(np.abs(every_pole)) > TABLE_6_2_FASTEST_POLE_RAD_S:
            too_fast.append(item.name)
    b1 = np.array(b1)
    reproduced = bool(b1.size) and not missing and not outside and not too_fast
    bar = f"coefficients within {TABLE_6_WIDENING:.0%} of Table 6.{configuration}'s ranges" + (
        f", poles at most {TABLE_6_2_FASTEST_POLE_RAD_S:g} rad/s" if configuration == 2 else "")
    return Finding(f"identified_family_{configuration}", bar,
                   f"{len(b1)} fits, b1 {b1.min() if b1.size else float('nan'):.3g}-"
                   f"{b1.max() if b1.size else float('nan'):.3g}; outside: "
                   + (", ".join(f"{name} ({'/'.join(out)})" for name, out in outside.items()) or "none")
                   + (f"; poles above {TABLE_6_2_FASTEST_POLE_RAD_S:g} rad/s in {too_fast}" if too_fast else "")
                   + (f"; no fit for {missing}" if missing else ""),
                   reproduced,
                   {"b1": b1.tolist(), "fast": fast, "missing": missing, "outside": outside,
                    "too_fast": too_fast})


def pump_flow_limit(parameter_set=DEFAULT_PARAMETER_SET, overrides=None) -> Finding:
    """Table 4.1: 28 cm^3/rev at 1775 rpm bounds the pump's flow at D*omega.

    Parameters
    ----------
    parameter_set : str, optional
        The parameter set the case runs on; default :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.
    overrides : dict, optional
        Dotted spec paths from the root -> values, set over the set's (see :func:`case`).
    """
    spec = case(1, 0, parameter_set, overrides)
    pump = spec.circuit.pump
    demanded = pump.flow_gain_m3_s_per_v * 10.0
    return Finding("pump_flow_limit", "28 cm^3/rev at 1775 rpm: at most 8.28e-4 m^3/s",
                   f"10 V asks {demanded:.3g} m^3/s, the limit is {pump.max_flow_m3_s:.3g} m^3/s",
                   pump.max_flow_m3_s <= 28e-6 * 1775 / 60 * (1 + 1e-9), {"max_flow_m3_s": pump.max_flow_m3_s})


FINDINGS = {
    "cbv_baseline_near_optimal": cbv_baseline_near_optimal,
    "cbv_published_optimum": cbv_published_optimum,
    "cbv_retraction_cycles": cbv_retraction_cycles,
    "pocv_pilot_ratio_cycles": pocv_pilot_ratio_cycles,
    "pocv_table52_overlap": pocv_table52_overlap,
    "pocv_low_load_vibration": pocv_low_load_vibration,
    "pocv_low_load_jerk": pocv_low_load_jerk,
    "pocv_zero_load_drift": pocv_zero_load_drift,
    "identified_family_1": lambda s=DEFAULT_PARAMETER_SET, o=None: identified_family(1, s, o),
    "identified_family_2": lambda s=DEFAULT_PARAMETER_SET, o=None: identified_family(2, s, o),
    "pump_flow_limit": pump_flow_limit,
}


# --- the valve-dynamics sweep ---------------------------------------------------------------------

#: The physical ranges the valve-dynamics sweep walks for both POCVs (docs/model.md, "Valve dynamics"):
#: small cartridge poppets ring at 50-300 Hz; a pilot orifice lags by up to tens of milliseconds. No
#: hysteresis by default; POCVs cracking at 2 bar: a reseat at 0.1-1 bar below it. No flow force by default
#: (``seat_area_m2`` 0); a seat of the valves' 44 mm^2 flow area is the middle of its range.
DYNAMICS_GRID = {"natural_frequency_hz": (50.0, 100.0, 200.0, 300.0), "damping_ratio": (0.3, 0.7, 1.0, 2.0),
                 "pilot_time_constant_s": (0.0, 0.002, 0.01, 0.03), "hysteresis_pa": (0.0,), "seat_area_m2": (0.0,)}
#: The findings the sweep checks at each setting.
DYNAMICS_FINDINGS = ("pocv_pilot_ratio_cycles", "pocv_table52_overlap", "pocv_zero_load_drift",
                     "pocv_low_load_jerk", "pocv_low_load_vibration")


def pocv_dynamics(natural_frequency_hz: float, damping_ratio: float, pilot_time_constant_s: float,
                  hysteresis_pa: float = 0.0, seat_area_m2: float = 0.0) -> dict:
    """Overrides (dotted paths from the root) that give both POCVs second-order dynamics.

    Parameters
    ----------
    natural_frequency_hz : float
        The poppets' natural frequency, Hz.
    damping_ratio : float
        Their damping ratio, -.
    pilot_time_constant_s : float
        Their pilot lag, s (0: none).
    hysteresis_pa : float, optional
        Their hysteresis, how far below cracking they reseat, Pa (default 0: none).
    seat_area_m2 : float, optional
        The seat area their jet's flow force acts over, m^2 (default 0: no flow force).
    """
    out = {}
    for valve in ("pocv_a", "pocv_b"):
        out.update({f"circuit.{valve}.dynamics.model": "second_order",
                    f"circuit.{valve}.dynamics.natural_frequency_hz": natural_frequency_hz,
                    f"circuit.{valve}.dynamics.damping_ratio": damping_ratio,
                    f"circuit.{valve}.dynamics.pilot_time_constant_s": pilot_time_constant_s,
                    f"circuit.{valve}.dynamics.hysteresis_pa": hysteresis_pa})
        if seat_area_m2 > 0.0:
            out[f"circuit.{valve}.flow_force.seat_area_m2"] = seat_area_m2
    return out


def valve_dynamics_sweep(grid=None, findings=DYNAMICS_FINDINGS, parameter_set=DEFAULT_PARAMETER_SET,
                         overrides=None, progress=None) -> list:
    """Configuration 1's findings at every point of a grid of POCV dynamics (both valves alike).

    Parameters
    ----------
    grid : dict, optional
        ``natural_frequency_hz``, ``damping_ratio``, ``pilot_time_constant_s``, ``hysteresis_pa``,
        ``seat_area_m2`` -> the values to walk; a name left out keeps :data:`DYNAMICS_GRID`'s.
    findings : sequence of str, optional
        Names in :data:`FINDINGS` to check at each point; default :data:`DYNAMICS_FINDINGS`.
    parameter_set : str, optional
        The parameter set the cases run on.
    overrides : dict, optional
        More dotted paths -> values, held at every point (over the grid's, where both set one: e.g.
        one POCV's ``hysteresis_pa``).
    progress : callable, optional
        Called with each row as it is done.

    Returns
    -------
    list of dict
        One row per point: its five settings, then each finding by name.
    """
    grid = {**DYNAMICS_GRID, **(grid or {})}
    rows = []
    for values in itertools.product(*(grid[name] for name in DYNAMICS_GRID)):
        settings = dict(zip(DYNAMICS_GRID, values))
        held = {**pocv_dynamics(**settings), **(overrides or {})}
        row = {**settings, **{name: FINDINGS[name](parameter_set, held) for name in findings}}
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def dynamics_sweep_line(row: dict) -> str:
    """One row of :func:`valve_dynamics_sweep` as a line of a Markdown table.

    Parameters
    ----------
    row : dict
        A row: the five settings and :class:`Finding` values by name.
    """
    cells = [f"{row['natural_frequency_hz']:g}", f"{row['damping_ratio']:g}",
             f"{row['pilot_time_constant_s'] * 1e3:g}", f"{row['hysteresis_pa'] / 1e5:g}",
             f"{row['seat_area_m2'] * 1e6:g}"]
    for name, value in row.items():
        if isinstance(value, Finding):
            cells.append(f"{'yes' if value.reproduced else 'no'}: {value.model}")
    return "| " + " | ".join(cells) + " |"


# --- the stated search ------------------------------------------------------------------------

#: The search's composite findings (``configs/thesis_rig/search.yaml``): each passes where every
#: finding in it is reproduced, its badness is how many are not. The simulations come first; the
#: identification (8 s a candidate) last, run only where they all pass (else counted as failed).
VALVE_ROWS = {
    # What second-order POCVs were built for (issue 27), and the row they must keep (the 0 kg vibration).
    "pocv_valve_rows": ("pocv_pilot_ratio_cycles", "pocv_table52_overlap", "pocv_zero_load_drift",
                        "pocv_low_load_jerk", "pocv_low_load_vibration", "identified_family_1"),
    # What the CBVs' poppets and hysteresis were built for, and the row they must keep (no limit cycle).
    "cbv_valve_rows": ("cbv_retraction_cycles", "identified_family_2"),
}


def _score(finding: str, parameter_set: str, overrides: dict) -> tuple:
    """(passes, badness, the finding or findings) of one candidate for a stage's finding."""
    if finding in VALVE_ROWS:
        found, failed = [], 0
        for name in VALVE_ROWS[finding]:
            expensive = name.startswith("identified_family")
            if expensive and failed:
                failed += 1
                continue
            f = FINDINGS[name](parameter_set, overrides)
            found.append(f)
            failed += 0 if f.reproduced else 1
        return failed == 0, failed, found
    if finding == "cbv_retraction_cycles":
        f = cbv_retraction_cycles(parameter_set, overrides)
        return f.reproduced, f.values["cycles"], f
    if finding == "identified_families":
        fits = [identified_family(c, parameter_set, overrides) for c in (1, 2)]
        bad = sum(len(f.values["fast"]) + len(f.values["missing"]) for f in fits)
        for c, f in zip((1, 2), fits):
            low, high = TABLE_B1_RANGE[c]
            b1 = np.array(f.values["b1"])
            bad += int(np.sum((b1 < low / 2) | (b1 > 2 * high)))
        # The calibration's own bar (b1 within 2x, no uncancelled pole from 15 rad/s), not the finding's.
        return bad == 0, bad, fits
    if finding == "pocv_low_load_vibration":
        f = pocv_low_load_vibration(parameter_set, overrides)
        return f.reproduced, -min(f.values["cycles"].values()), f
    raise ValueError(f"search: unknown finding {finding!r}")


@dataclass
class StageOutcome:
    """One stage of one sweep: the values it chose and every candidate's (values, passes, badness).

    Attributes
    ----------
    name : str
        The stage's name in the search file.
    chosen : dict
        Dotted spec path -> the value the stage chose.
    rows : list of tuple
        ``(candidate, passes, badness)`` of each candidate tried, in order: its values by
        dotted path, whether its finding passed, and how far it was from passing (lower is better).
    """

    name: str
    chosen: dict
    rows: list


def _check_stage(stage: dict) -> None:
    """Refuse a stage of the search file that cannot run, naming it, before any stage runs."""
    name = stage.get("name", "?")
    for key in ("name", "finding", "grid"):
        if key not in stage:
            raise ValueError(f"search: stage {name!r} has no {key!r}")
    if stage["finding"] not in VALVE_ROWS and stage["finding"] not in ("cbv_retraction_cycles", "identified_families",
                                                                        "pocv_low_load_vibration"):
        raise ValueError(f"search: stage {name!r}: unknown finding {stage['finding']!r}")
    if not isinstance(stage["grid"], dict) or not stage["grid"] or not all(stage["grid"].values()):
        raise ValueError(f"search: stage {name!r}: grid must map each path to a non-empty list of values")
    adopt = stage.get("adopt", "least_bad")
    if adopt not in ("least_bad", "passing"):
        raise ValueError(f"search: stage {name!r}: adopt must be least_bad or passing, not {adopt!r}")
    if adopt == "passing" and "first" not in stage:
        raise ValueError(f"search: stage {name!r}: adopt: passing keeps the first candidate, so it needs one "
                         "(first: {} for the model as it stands)")
    known = set(stage["grid"]) | set(stage.get("fixed", {}))
    for target, source in stage.get("tied", {}).items():
        if source not in known:
            raise ValueError(f"search: stage {name!r}: {target} is tied to {source}, which is neither in its grid "
                             "nor fixed")


def search(path="configs/thesis_rig/search.yaml", progress=print) -> tuple[dict, list]:
    """Run the stages of ``path``; return the chosen values (dotted paths) and each stage's outcome.

    A stage's candidates are its ``first`` candidate if it gives one (the model
    as it stands: ``{}``), then its grid's points in the order written (the
    file lists each parameter from the most to the least plausible value),
    each with the stage's ``fixed`` values and its ``tied`` copies. It chooses
    the first candidate whose finding passes; when none does, the one with
    the least badness, or with ``adopt: passing`` the first candidate (new
    states are taken only where they reproduce what they were built for).
    The values chosen so far are held in later stages; ``sweeps`` repeats
    the whole sequence. A candidate scored once is not run again.

    Parameters
    ----------
    path : path-like, optional
        The search file; default ``configs/thesis_rig/search.yaml`` (relative to the working folder).
    progress : callable, optional
        Called with one line of text per candidate; default :func:`print`.
    """
    spec = yaml.safe_load(Path(path).read_text())
    start = spec["start"]
    chosen = {}
    outcomes = []
    scored = {}
    for stage in spec["stages"]:
        _check_stage(stage)
    for sweep in range(int(spec.get("sweeps", 1))):
        for stage in spec["stages"]:
            adopt = stage.get("adopt", "least_bad")
            names = list(stage["grid"])
            tied = stage.get("tied", {})
            candidates = [dict(stage["first"])] if "first" in stage else []
            for values in itertools.product(*(stage["grid"][n] for n in names)):
                candidate = {**stage.get("fixed", {}), **dict(zip(names, values))}
                candidate.update({t: candidate[s] for t, s in tied.items()})
                candidates.append(candidate)
            # The stage's own values from an earlier sweep are not held: its first candidate is the model
            # as the other stages leave it.
            own = set(names) | set(stage.get("fixed", {})) | set(tied) | set(stage.get("first", {}))
            chosen = {k: v for k, v in chosen.items() if k not in own}
            rows = []
            best = None
            for candidate in candidates:
                held = {**chosen, **candidate}
                key = (stage["finding"], tuple(sorted((k, repr(float(v) if isinstance(v, int) else v))
                                                      for k, v in held.items())))
                if key not in scored:
                    passes, badness, found = _score(stage["finding"], start, held)
                    reproduced = [f.name for f in found if f.reproduced] if stage["finding"] in VALVE_ROWS else []
                    scored[key] = passes, badness, reproduced
                passes, badness, reproduced = scored[key]
                rows.append((candidate, passes, badness))
                shown = {n: candidate[n] for n in names if n in candidate} or "as it stands"
                progress(f"  sweep {sweep + 1} {stage['name']}: {shown} -> {'passes' if passes else 'fails'} "
                         f"({badness})" + (f", reproduces {', '.join(reproduced)}" if reproduced else ""))
                if passes:
                    best = candidate
                    break
            if best is None:
                best = rows[0][0] if adopt == "passing" else min(rows, key=lambda row: row[2])[0]
            chosen.update(best)
            outcomes.append(StageOutcome(stage["name"], best, rows))
    return chosen, outcomes


def _shown(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) else str(value)


def shipped_differences(chosen: dict, parameter_set=DEFAULT_PARAMETER_SET) -> list[str]:
    """Where the search's choice differs from the shipped set (empty: it reproduces it).

    A path the set does not give is compared with the spec's default.

    Parameters
    ----------
    chosen : dict
        Dotted spec path -> value, as :func:`search` returns it.
    parameter_set : str, optional
        The shipped set to compare with; default
        :data:`~hydrosize.specs.parameter_sets.DEFAULT_PARAMETER_SET`.

    Raises
    ------
    PathError
        A path that names no field of either configuration's spec.
    """
    from hydrosize.specs.params import PathError, value_at

    shipped = PARAMETER_SETS[parameter_set].values
    out = []
    for path, value in chosen.items():
        if path in shipped:
            have = shipped[path].value
        else:
            errors = []
            for configuration in (1, 2):
                try:
                    have = value_at(case(configuration, 0, parameter_set), path)
                    break
                except PathError as error:
                    errors.append(str(error))
            else:
                raise PathError(f"search chose {path}, which neither configuration has: {errors[-1]}")
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (value, have))
        same = bool(np.isclose(float(value), float(have), rtol=1e-9)) if numbers else value == have
        if not same:
            out.append(f"{path}: search {_shown(value)}, shipped {_shown(have)}")
    return out


def main(argv=None) -> int:
    """``python -m hydrosize.thesis_rig [search.yaml] [--findings-only | --dynamics-sweep [--damping-ratio 0.7,2
    ...]]``: rerun the search, compare, check findings (or walk :data:`DYNAMICS_GRID`, or the values given).

    Parameters
    ----------
    argv : list of str, optional
        The command's arguments, without the program's name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit status: 1 where the search's choice differs from the shipped set, else 0.
    """
    import argparse

    parser = argparse.ArgumentParser(prog="python -m hydrosize.thesis_rig")
    parser.add_argument("search", nargs="?", default="configs/thesis_rig/search.yaml")
    parser.add_argument("--findings-only", action="store_true")
    parser.add_argument("--dynamics-sweep", action="store_true",
                        help="check configuration 1's findings over DYNAMICS_GRID's POCV dynamics instead")
    for name, unit in (("natural_frequency_hz", "Hz"), ("damping_ratio", "-"), ("pilot_time_constant_s", "s"),
                       ("hysteresis_pa", "Pa"), ("seat_area_m2", "m^2, 0: no flow force")):
        parser.add_argument("--" + name.replace("_", "-"), metavar="VALUES",
                            help=f"with --dynamics-sweep: comma-separated {name} ({unit}) instead of DYNAMICS_GRID's")
    args = parser.parse_args(argv)
    if args.dynamics_sweep:
        grid = {name: tuple(float(v) for v in getattr(args, name).split(","))
                for name in DYNAMICS_GRID if getattr(args, name) is not None}
        print("| f_n (Hz) | zeta | tau_pilot (ms) | hysteresis (bar) | seat (mm^2) | " + " | ".join(DYNAMICS_FINDINGS)
              + " |")
        print("|---" * (5 + len(DYNAMICS_FINDINGS)) + "|")
        valve_dynamics_sweep(grid, progress=lambda row: print(dynamics_sweep_line(row), flush=True))
        return 0
    status = 0
    if not args.findings_only:
        chosen, _ = search(args.search)
        differences = shipped_differences(chosen)
        print("search chose: " + ", ".join(f"{k} = {_shown(v)}" for k, v in chosen.items()))
        if differences:
            status = 1
            print("differs from the shipped set " + DEFAULT_PARAMETER_SET + ": " + "; ".join(differences))
        else:
            print(f"reproduces the shipped set {DEFAULT_PARAMETER_SET}")
    print(f"thesis findings on {DEFAULT_PARAMETER_SET}:")
    for name, check in FINDINGS.items():
        print("  " + check().line(), flush=True)
    return status


if __name__ == "__main__":
    raise SystemExit(main())
