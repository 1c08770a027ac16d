"""Analysis of a controller and prefilter on the whole family: independent of
the bounds, on a dense frequency grid and a plant set denser than the design's.

Every spec becomes a margin in dB at each frequency (positive: met), with the
plant that sets it; closed-loop stability is checked from the poles of every
plant's loop; the family's step responses are compared with the step
responses of T_L and T_U.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from hydrosize.lti import PlantFamily, Zpk
from hydrosize.qft.requirements import KINDS, Requirement, Tracking

__all__ = ["analyse", "Analysis", "CANCELLED_POLE_PER_S", "closed_loop_poles", "family_step_responses",
           "LoopMetrics", "max_real_pole", "measure_noise_band", "rows_table", "spec_margins", "SpecMargin", "TableRow"]

# A closed-loop pole this close to the imaginary axis, 1/s (a time constant of 30 years), is an exact
# pole-zero cancellation on it: the controller's integrator against an identified plant's zero at
# s = 0 (leakage against the position load makes the velocity's DC gain zero). It neither grows nor is
# driven by the error, so stability is judged without it; what rounding leaves of it is +/-1e-13.
CANCELLED_POLE_PER_S = 1e-9


def _db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


@dataclass
class SpecMargin:
    """One spec checked over frequency.

    Attributes
    ----------
    name : str
    frequency_rad_s : ndarray, shape (m,)
    margin_db : ndarray, shape (m,)
        Worst margin over the plants at each frequency (nan outside the spec's range).
    worst_plant : ndarray of int, shape (m,)
        The plant that sets it (-1 outside the range, or where it came from a box).
    worst_parameters : ndarray, shape (m, p), optional
        For a worst case over a parameter box: the parameters of the plant that
        sets the margin at each frequency.
    """

    name: str
    frequency_rad_s: np.ndarray
    margin_db: np.ndarray
    worst_plant: np.ndarray
    worst_parameters: Optional[np.ndarray] = None

    @property
    def worst(self) -> tuple[float, float, int]:
        """(margin dB, frequency rad/s, plant) at the worst frequency."""
        if np.all(np.isnan(self.margin_db)):
            return np.inf, np.nan, -1
        k = int(np.nanargmin(self.margin_db))
        return float(self.margin_db[k]), float(self.frequency_rad_s[k]), int(self.worst_plant[k])


def _worst(margin):
    """Min over plants (axis 0) and its argmin, nan-safe for all-nan columns."""
    filled = np.where(np.isnan(margin), np.inf, margin)
    plant = np.argmin(filled, axis=0)
    return np.take_along_axis(filled, plant[None, :], axis=0)[0], plant


def spec_margins(frequency_rad_s, plant_response, controller_response, requirements: Sequence[Requirement],
                 tracking: Optional[Tracking] = None, prefilter_response=None,
                 tracking_slack_fraction: float = 0.0) -> list:
    """Margin of every spec at every frequency, worst over the plants.

    Parameters
    ----------
    frequency_rad_s : ndarray, shape (m,)
    plant_response : ndarray, shape (n, m)
        P_i(jw).
    controller_response : ndarray, shape (m,)
        G(jw).
    requirements : sequence of Requirement
    tracking : Tracking, optional
    prefilter_response : ndarray, shape (m,), optional
        F(jw). With it, tracking is |F T_i| between |T_L| and |T_U|; without
        it, the loop-only spread max|T_i| / min|T_i| <= |T_U|/|T_L| (what the
        bounds impose, less ``tracking_slack_fraction``), row ``tracking_spread``.
    tracking_slack_fraction : float
        See above.

    Returns
    -------
    list of SpecMargin
    """
    w = np.asarray(frequency_rad_s, dtype=float)
    P = np.asarray(plant_response)
    G = np.asarray(controller_response)[None, :]
    L = G * P
    one_plus = 1 + L
    out = []
    for req in requirements:
        weight_db = _db(req.weight.magnitude(w))[None, :]
        numerator = KINDS[req.kind]
        if numerator == "L":
            value = L / one_plus
        elif numerator == "1":
            value = 1 / one_plus
        elif numerator == "P":
            value = P / one_plus
        else:
            value = G / one_plus
        margin = weight_db - _db(value)
        margin[:, ~req.applies(w)] = np.nan
        worst, plant = _worst(margin)
        worst = np.where(req.applies(w), worst, np.nan)
        out.append(SpecMargin(req.name, w, worst, np.where(req.applies(w), plant, -1)))
    if tracking is not None:
        on = tracking.applies(w)
        t_db = _db(L / one_plus)
        if prefilter_response is None:
            spread = t_db.max(axis=0) - t_db.min(axis=0)
            margin = tracking.spread_db(w) * (1 - tracking_slack_fraction) - spread
            plant = np.argmax(t_db, axis=0)
            out.append(SpecMargin("tracking_spread", w, np.where(on, margin, np.nan), np.where(on, plant, -1)))
        else:
            ft = t_db + _db(prefilter_response)[None, :]
            margin = np.minimum(_db(tracking.upper(w))[None, :] - ft, ft - _db(tracking.lower(w))[None, :])
            margin[:, ~on] = np.nan
            worst, plant = _worst(margin)
            out.append(SpecMargin("tracking", w, np.where(on, worst, np.nan), np.where(on, plant, -1)))
    return out


def closed_loop_poles(controller: Zpk, family: PlantFamily) -> list:
    """Roots of den_G den_P + num_G num_P for every plant (the closed-loop poles).

    Parameters
    ----------
    controller : Zpk
    family : PlantFamily
        Must be rational.

    Returns
    -------
    list of ndarray of complex
    """
    num_g, den_g = controller.num_den()
    out = []
    for num_p, den_p in zip(family.num, family.den):
        char = np.polyadd(np.polymul(den_g, den_p), np.polymul(num_g, num_p))
        out.append(np.roots(np.trim_zeros(char, "f")))
    return out


def max_real_pole(controller: Zpk, family: PlantFamily) -> np.ndarray:
    """Largest real part of the closed-loop poles of each plant, 1/s, leaving out a pole within
    :data:`CANCELLED_POLE_PER_S` of the imaginary axis (an exact cancellation on it).

    Parameters
    ----------
    controller : Zpk
        The continuous controller G(s).
    family : PlantFamily
        Must be rational; one value per plant, -inf for a plant whose closed loop has no other pole.
    """
    kept = [r[np.abs(r.real) > CANCELLED_POLE_PER_S] for r in closed_loop_poles(controller, family)]
    return np.array([r.real.max() if r.size else -np.inf for r in kept])


@dataclass
class TableRow:
    """One line of the pass/fail table.

    Attributes
    ----------
    spec : str
    required : bool
        False for informational rows (the step envelope): they do not decide ``all_specs_met``.
    met : bool
    worst_margin : float
        dB for frequency specs; 1/s (minus the largest pole real part) for stability;
        output units for the step envelope.
    margin_units : str
    worst_frequency_rad_s : float
        nan where not a frequency spec.
    worst_time_s : float
        nan unless the step envelope.
    worst_plant : int
        Index in the analysis plant set (-1 where the worst plant came from the box, below).
    worst_parameters : tuple of float
        The worst plant's parameters where the row is a worst case over a parameter
        box (empty for a verdict on samples).
    method : str
        How the worst case was found: ``samples`` (a verdict on the plants checked),
        ``edges (exact)``, ``edge theorem (exact)``, ``vertex hull (mapping theorem)``,
        ``search`` or ``search (not proven)``.
    """

    spec: str
    required: bool
    met: bool
    worst_margin: float
    margin_units: str
    worst_frequency_rad_s: float = np.nan
    worst_time_s: float = np.nan
    worst_plant: int = -1
    worst_parameters: tuple = ()
    method: str = "samples"


@dataclass
class LoopMetrics:
    """Classical numbers of the loop.

    Attributes
    ----------
    crossover_rad_s : float
        Nominal loop's last 0 dB crossing.
    crossover_range_rad_s : (float, float)
        Over the family.
    gain_margin_db, phase_margin_deg : float
        Nominal loop (control.stability_margins).
    worst_gain_margin_db, worst_phase_margin_deg : float
        Smallest over the family, from the dense grid.
    robust_stability_peak_db : float
        max over plants and frequencies of |L/(1+L)|.
    hf_gain_db : float
        |lim s^r G| of the controller, dB (r = relative degree).
    relative_degree : int
    noise_band_gain_db : float
        The controller's peak gain over the noise band, dB (:mod:`hydrosize.qft.noise`):
        what sensor noise reaches the command with; NaN without a crossover.
    noise_band_peak_rad_s : float
        Where that peak is, rad/s.
    noise_band_rad_s : (float, float)
        The band, rad/s: from the nominal crossover to two decades above it, or as stated
        (``qft.noise_band_rad_s``).
    """

    crossover_rad_s: float
    crossover_range_rad_s: tuple
    gain_margin_db: float
    phase_margin_deg: float
    worst_gain_margin_db: float
    worst_phase_margin_deg: float
    robust_stability_peak_db: float
    hf_gain_db: float
    relative_degree: int
    noise_band_gain_db: float = np.nan
    noise_band_peak_rad_s: float = np.nan
    noise_band_rad_s: tuple = (np.nan, np.nan)


@dataclass
class Analysis:
    """Everything the analysis found.

    Attributes
    ----------
    rows : list of TableRow
    margins : list of SpecMargin
        Per-frequency margins behind the frequency rows.
    metrics : LoopMetrics
    frequency_rad_s : ndarray, shape (m,)
        rad/s.
    closed_loop_min_db, closed_loop_max_db : ndarray, shape (m,)
        Min and max over the plants of |F T_i|, dB (the tracking envelope).
    time_s : ndarray, shape (t,)
        s.
    step_min, step_max : ndarray, shape (t,)
        Min and max over the plants of the unit-step response of F T_i
        (zero without a tracking spec or for a data family).
    step_lower, step_upper : ndarray, shape (t,)
        Step responses of T_L and T_U.
    max_real_pole : ndarray, shape (n,)
        1/s.
    plants : int
        Plants in the sampled set (the step responses, the sampled rows).
    parameter_names : tuple of str
        The box's parameters where the frequency and stability rows are a worst
        case over a parameter box (empty: a verdict on the samples).
    """

    rows: list
    margins: list
    metrics: LoopMetrics
    frequency_rad_s: np.ndarray
    closed_loop_min_db: np.ndarray
    closed_loop_max_db: np.ndarray
    time_s: np.ndarray
    step_min: np.ndarray
    step_max: np.ndarray
    step_lower: np.ndarray
    step_upper: np.ndarray
    max_real_pole: np.ndarray
    plants: int
    parameter_names: tuple = ()

    @property
    def over_box(self) -> bool:
        """True if the rows hold for the whole parameter box, not only the plants sampled."""
        return bool(self.parameter_names)

    def describe_plant(self, row: TableRow) -> str:
        """The worst plant of a row: its parameters (box) or its index in the plant set.

        Parameters
        ----------
        row : TableRow
            A row of this analysis; ``-`` where it names no plant.
        """
        if row.worst_parameters:
            return ", ".join(f"{n}={v:.5g}" for n, v in zip(self.parameter_names, row.worst_parameters))
        return f"plant {row.worst_plant}" if row.worst_plant >= 0 else "-"

    @property
    def all_specs_met(self) -> bool:
        """Every required row met."""
        return all(r.met for r in self.rows if r.required)

    def row(self, spec: str) -> TableRow:
        """The row of one spec.

        Parameters
        ----------
        spec : str
            The row's spec name: a requirement's name, ``closed_loop_stability``, ``tracking`` or
            ``tracking_spread``, ``step_envelope``.

        Raises
        ------
        KeyError
            No row has that name (the message lists the rows there are).
        """
        for row in self.rows:
            if row.spec == spec:
                return row
        raise KeyError(f"no row {spec!r}; rows: {', '.join(r.spec for r in self.rows)}")

    def table(self) -> str:
        """The pass/fail table as aligned text."""
        lines = rows_table(self.rows).splitlines()
        if self.over_box:
            lines.append("worst cases over the whole parameter box (plant -1: found in the box):")
            for r in self.rows:
                if r.worst_parameters:
                    lines.append(f"  {r.spec}: {self.describe_plant(r)} [{r.method}]")
        stability = [r for r in self.rows if r.spec == "closed_loop_stability"]
        if stability and not stability[0].met:
            lines.append(f"(the closed loop with {self.describe_plant(stability[0])} is unstable: no "
                         f"frequency-domain spec holds, whatever its margin)")
        return "\n".join(lines)


def rows_table(rows) -> str:
    """Pass/fail rows as an aligned text table: spec, met, worst margin, where, plant.

    Parameters
    ----------
    rows : sequence of TableRow
        An analysis's rows (the continuous :class:`Analysis`'s or a sampled one's).
    """
    lines = [f"{'spec':<24}{'met':<6}{'worst margin':>16}  {'at':>14}  plant"]
    for r in rows:
        where = (f"{r.worst_frequency_rad_s:.4g} rad/s" if np.isfinite(r.worst_frequency_rad_s)
                 else f"{r.worst_time_s:.3g} s" if np.isfinite(r.worst_time_s) else "-")
        tag = ("yes" if r.met else "NO") + ("" if r.required else "*")
        lines.append(f"{r.spec:<24}{tag:<6}{r.worst_margin:>11.4g} {r.margin_units:<4} {where:>14}  {r.worst_plant}")
    lines.append("(* informational: not part of all_specs_met)")
    return "\n".join(lines)


def measure_noise_band(controller_response, crossover_rad_s: float, sample_time_s=None, stated_rad_s=None):
    """The noise-band gain of a controller (:mod:`hydrosize.qft.noise`) whose nominal loop
    crosses over at ``crossover_rad_s``.

    Parameters
    ----------
    controller_response : callable
        ``w -> C`` at frequencies ``w`` (rad/s): C(jw), or C(e^{jwT}) for a sampled controller.
    crossover_rad_s : float
        The nominal loop's crossover (last 0 dB crossing), rad/s; NaN: none.
    sample_time_s : float, optional
        The controller runs sampled: the band ends at the Nyquist frequency.
    stated_rad_s : (float, float), optional
        The band stated in the spec (``qft.noise_band_rad_s``).

    Returns
    -------
    NoiseBandGain
        NaNs without a crossover or a stated band (nothing to measure).
    """
    from hydrosize.qft.noise import NoiseBandGain, noise_band, noise_band_gain

    if stated_rad_s is None and not np.isfinite(crossover_rad_s):
        return NoiseBandGain(np.nan, np.nan, (np.nan, np.nan))
    return noise_band_gain(controller_response, noise_band(crossover_rad_s, sample_time_s, stated_rad_s))


def _crossings(frequency_rad_s, loop):
    """Per plant: crossover (last 0 dB crossing), PM (deg) and GM (dB) from a dense grid."""
    mag_db = _db(loop)
    phase = np.degrees(np.unwrap(np.angle(loop), axis=-1))
    n = loop.shape[0]
    crossover = np.full(n, np.nan)
    pm = np.full(n, np.inf)
    gm = np.full(n, np.inf)
    for i in range(n):
        down = np.flatnonzero((mag_db[i, :-1] >= 0) & (mag_db[i, 1:] < 0))
        up = np.flatnonzero((mag_db[i, :-1] < 0) & (mag_db[i, 1:] >= 0))
        for k in np.concatenate([down, up]):
            wrapped = (phase[i, k] + 180.0) % 360.0
            pm[i] = min(pm[i], min(wrapped, 360.0 - wrapped) if wrapped > 180 else wrapped)
        if down.size:
            crossover[i] = frequency_rad_s[down[-1]]
        shifted = (phase[i] + 180.0) / 360.0
        cross = np.flatnonzero(np.floor(shifted[:-1]) != np.floor(shifted[1:]))
        for k in cross:
            if mag_db[i, k] < 0:
                gm[i] = min(gm[i], -mag_db[i, k])
    return crossover, pm, gm


def family_step_responses(controller: Zpk, prefilter: Zpk, family: PlantFamily, time_s) -> np.ndarray:
    """Unit-step responses of F G P_i/(1 + G P_i) for every plant.

    Each closed loop is put in state space and stepped exactly (a step is its
    own zero-order hold): x_{k+1} = e^{A dt} x_k + A^{-1}(e^{A dt} - I) B, all
    plants at once.

    Parameters
    ----------
    controller, prefilter : Zpk
    family : PlantFamily
        Rational.
    time_s : ndarray
        Evenly spaced times from 0, s.

    Returns
    -------
    ndarray, shape (n, t)
    """
    from scipy import signal

    from hydrosize.qft.expm import expm_stack

    t = np.asarray(time_s, dtype=float)
    dt = t[1] - t[0]
    num_g, den_g = controller.num_den()
    num_f, den_f = prefilter.num_den()
    systems = []
    for num_p, den_p in zip(family.num, family.den):
        num = np.polymul(num_f, np.polymul(num_g, num_p))
        den = np.polymul(den_f, np.polyadd(np.polymul(den_g, den_p), np.polymul(num_g, num_p)))
        systems.append(signal.tf2ss(np.trim_zeros(num, "f"), np.trim_zeros(den, "f")))
    order = max(a.shape[0] for a, *_ in systems)
    n = len(systems)
    aug = np.zeros((n, order + 1, order + 1))
    Cm = np.zeros((n, order))
    Dm = np.zeros(n)
    for i, (a, b, c, d) in enumerate(systems):
        k = a.shape[0]
        # Augmented exponential gives both e^{A dt} and the integral of e^{A s} B.
        aug[i, :k, :k], aug[i, :k, order] = a * dt, b[:, 0] * dt
        Cm[i, :k], Dm[i] = c[0], d[0, 0]
    e = expm_stack(aug)                        # every plant's at once
    Ad, Bd = e[:, :order, :order], e[:, :order, order]
    x = np.zeros((n, order))
    y = np.zeros((n, t.size))
    for j in range(t.size):
        y[:, j] = np.einsum("ij,ij->i", Cm, x) + Dm
        x = np.einsum("ijk,ik->ij", Ad, x) + Bd
    return y


def analyse(controller: Zpk, prefilter: Zpk, family: PlantFamily, requirements: Sequence[Requirement],
            tracking: Optional[Tracking], frequency_rad_s, time_s, box=None, noise_band_rad_s=None) -> Analysis:
    """Check a continuous controller and prefilter on every plant of ``family``,
    or, given the parameter ``box`` the family was sampled from, over the whole box.

    Parameters
    ----------
    controller, prefilter : Zpk
    family : PlantFamily
        The (dense) analysis plant set; for a data family only the frequency rows are checked.
    requirements : sequence of Requirement
    tracking : Tracking, optional
    frequency_rad_s : ndarray
        Dense frequency grid, rad/s.
    time_s : ndarray
        Times of the step responses, s.
    box : UncertainPlant, optional
        With it, the stability and frequency rows are the worst case over the
        whole box (:func:`hydrosize.qft.certify.certify`); the step envelope
        stays on the plants of ``family``.
    noise_band_rad_s : (float, float), optional
        The noise band stated in the spec; default from the nominal crossover
        (:func:`hydrosize.qft.noise.noise_band`).

    Returns
    -------
    Analysis
    """
    import control

    w = np.asarray(frequency_rad_s, dtype=float)
    P = family.response(w)
    G = controller.response(w)
    F = prefilter.response(w)
    margins = spec_margins(w, P, G, requirements, tracking, F)
    rows = []
    if family.is_rational:
        poles = max_real_pole(controller, family)
        worst = int(np.argmax(poles))
        rows.append(TableRow("closed_loop_stability", True, bool(np.all(poles < 0)), float(-poles[worst]),
                             "1/s", worst_plant=worst))
    else:
        poles = np.full(family.size, np.nan)
    # |T|, |S|, the tracking spread say nothing about a loop that is unstable: with one
    # unstable closed loop no frequency-domain spec is met (an unstable given loop once
    # showed robust stability and tracking as met).
    unstable = np.flatnonzero(~(poles < 0)) if family.is_rational else np.zeros(0, dtype=int)
    for m in margins:
        value, where, plant = m.worst
        met = bool(value >= 0) and unstable.size == 0
        rows.append(TableRow(m.name, True, met, value, "dB", where, worst_plant=plant))
    L = G[None, :] * P
    T = L / (1 + L)
    closed_db = _db(F[None, :] * T)
    closed_min_db, closed_max_db = closed_db.min(axis=0), closed_db.max(axis=0)
    names = ()
    if box is not None:
        rows, margins, envelope = _rows_over_box(controller, prefilter, box, requirements, tracking, w)
        names = box.names
        if envelope is not None:
            closed_min_db, closed_max_db = envelope
    t = np.asarray(time_s, dtype=float)
    step = np.zeros((family.size, t.size))
    step_lo = step_hi = np.zeros(t.size)
    if tracking is not None and family.is_rational:
        step_lo, step_hi = tracking.step_bounds(t)
        step = family_step_responses(controller, prefilter, family, t)
        margin = np.minimum(step_hi[None, :] - step, step - step_lo[None, :])
        i, k = np.unravel_index(np.argmin(margin), margin.shape)
        rows.append(TableRow("step_envelope", False, bool(margin[i, k] >= -1e-9), float(margin[i, k]), "-",
                             worst_time_s=float(t[k]), worst_plant=int(i)))
    crossover, pm, gm = _crossings(w, L)
    nominal = family.nominal_index
    if family.is_rational:
        loop = controller.to_tf() * control.tf(np.trim_zeros(family.num[nominal], "f"), family.den[nominal])
        gm_n, pm_n = control.stability_margins(loop)[:2]
        gm_n_db = float(20 * np.log10(gm_n)) if np.isfinite(gm_n) and gm_n > 0 else np.inf
    else:
        gm_n_db, pm_n = float(gm[nominal]), float(pm[nominal])
    crossed = crossover[np.isfinite(crossover)]  # a loop below 0 dB everywhere has no crossover
    noise = measure_noise_band(controller.response, float(crossover[nominal]), None, noise_band_rad_s)
    metrics = LoopMetrics(
        crossover_rad_s=float(crossover[nominal]),
        crossover_range_rad_s=(float(crossed.min()), float(crossed.max())) if crossed.size else (np.nan, np.nan),
        gain_margin_db=gm_n_db, phase_margin_deg=float(pm_n),
        worst_gain_margin_db=float(np.min(gm)), worst_phase_margin_deg=float(np.min(pm)),
        robust_stability_peak_db=float(_db(T).max()), hf_gain_db=controller.hf_gain_db,
        relative_degree=controller.relative_degree, noise_band_gain_db=noise.gain_db,
        noise_band_peak_rad_s=noise.frequency_rad_s, noise_band_rad_s=noise.band_rad_s)
    return Analysis(rows, margins, metrics, w, closed_min_db, closed_max_db, t, step.min(axis=0),
                    step.max(axis=0), step_lo, step_hi, poles, family.size, names)


def _rows_over_box(controller, prefilter, box, requirements, tracking, w, controller_response=None):
    """Stability and frequency rows as the worst case over the box, their margins, and the |F T| envelope."""
    from hydrosize.qft.certify import certify

    cert = certify(controller, box, requirements, tracking, w, prefilter=prefilter,
                   controller_response=controller_response)
    st = cert.stability
    rows = [TableRow("closed_loop_stability", True, st.stable, st.margin_per_s, "1/s",
                     worst_parameters=tuple(map(float, st.worst_parameters)), method=st.method)]
    margins = []
    for spec in cert.specs:
        met = bool(spec.margin_db_refined >= 0) and st.stable
        rows.append(TableRow(spec.name, True, met, spec.margin_db_refined, "dB", spec.frequency_rad_s_refined,
                             worst_parameters=tuple(map(float, spec.parameters_refined)), method=cert.method))
        margins.append(SpecMargin(spec.name, w, spec.margin_db, np.full(w.size, -1), spec.worst_parameters))
    envelope = None
    if cert.tracking_high_db is not None:
        f_db = _db(prefilter.response(w))
        envelope = (f_db + cert.tracking_low_db, f_db + cert.tracking_high_db)
    return rows, margins, envelope
