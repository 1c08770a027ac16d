"""The analysis repeated on the sampled loop: C(z) and F(z) from
:func:`hydrosize.lti.discretise`, the plants discretised by ZOH (as a D/A
converter holds the command)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from hydrosize.lti import DiscreteFilter, PlantFamily
from hydrosize.qft.analysis import CANCELLED_POLE_PER_S, TableRow, _crossings, measure_noise_band, spec_margins
from hydrosize.qft.expm import expm_stack
from hydrosize.qft.noise import NoiseBandGain
from hydrosize.qft.requirements import Requirement, Tracking

__all__ = ["analyse_sampled", "closed_loop_pole_radius", "SampledAnalysis"]


def _zoh_plants(family: PlantFamily, sample_time_s: float):
    """ZOH equivalents of every plant: one stacked matrix exponential, then back to num/den.

    Returns a list of ``((num, den), (phi, gamma, c, d))``: each plant's pulse transfer function
    and the state-space form it came from (the closed loop's poles are taken from the latter).
    """
    from scipy import signal

    systems = [signal.tf2ss(np.trim_zeros(num, "f"), den) for num, den in zip(family.num, family.den)]
    order = max(a.shape[0] for a, *_ in systems)
    aug = np.zeros((len(systems), order + 1, order + 1))
    for i, (a, b, _, _) in enumerate(systems):
        k = a.shape[0]
        aug[i, :k, :k], aug[i, :k, order] = a * sample_time_s, b[:, 0] * sample_time_s
    e = expm_stack(aug)
    out = []
    for i, (a, b, c, d) in enumerate(systems):
        k = a.shape[0]
        phi, gamma = e[i, :k, :k], e[i, :k, order:order + 1]
        numd, dend = signal.ss2tf(phi, gamma, c, d)
        out.append(((np.atleast_1d(np.squeeze(numd)), np.atleast_1d(dend)), (phi, gamma, c, d)))
    return out


def closed_loop_pole_radius(controller: DiscreteFilter, plant, sample_time_s: float) -> float:
    """Largest |z| of the poles of C(z) in unity negative feedback around a sampled plant, leaving
    out a pole within :data:`~hydrosize.qft.analysis.CANCELLED_POLE_PER_S` of the unit circle
    (an exact cancellation on it, as the continuous analysis does); 0 if none is left.

    From the eigenvalues of the loop's state-space matrix, not the roots of its characteristic
    polynomial: an integrator, a corner near 0 rad/s and a plant's slow pole cluster the
    polynomial's roots within 1e-6 of z = 1, where ``np.roots`` errs by more than their distance
    from the unit circle (a loop stable to 1e-3 1/s read as unstable).

    Parameters
    ----------
    controller : DiscreteFilter
        C(z).
    plant : tuple of ndarray
        The sampled plant's ``(phi, gamma, c, d)``: x+ = phi x + gamma u, y = c x + d u.
    sample_time_s : float
        The sampling period, s.
    """
    from scipy import signal

    ap, bp, cp, dp = (np.atleast_2d(np.asarray(m, dtype=float)) for m in plant)
    num = np.trim_zeros(np.asarray(controller.num, dtype=float), "f")
    ac, bc, cc, dc = (np.atleast_2d(m) for m in signal.tf2ss(num, np.asarray(controller.den, dtype=float)))
    g = 1.0 / (1.0 + float(dc[0, 0]) * float(dp[0, 0]))   # u = g (Cc xc - Dc Cp xp), y = Cp xp + Dp u
    top = np.hstack([ap - g * bp @ dc @ cp, g * bp @ cc])
    bottom = np.hstack([-g * bc @ cp, ac - g * bc @ dp @ cc])
    radius = np.abs(np.linalg.eigvals(np.vstack([top, bottom])))
    kept = radius[np.abs(radius - 1.0) > CANCELLED_POLE_PER_S * sample_time_s]   # |ln|z|| ~ ||z| - 1| there
    return float(kept.max()) if kept.size else 0.0


@dataclass
class SampledAnalysis:
    """The analysis on the sampled loop.

    Attributes
    ----------
    rows : list of TableRow
    margins : list of SpecMargin
    frequency_rad_s : ndarray
        The analysis grid below Nyquist.
    max_pole_magnitude : ndarray, shape (n,)
        Largest |z| of each plant's closed loop.
    broken : list of str
        Specs met by the continuous design but not by the sampled one.
    noise_band : NoiseBandGain
        C(z)'s peak gain from the sampled nominal loop's crossover to Nyquist (or over
        the stated band): the sensor noise the command carries.
    """

    rows: list
    margins: list
    frequency_rad_s: np.ndarray
    max_pole_magnitude: np.ndarray
    broken: list
    noise_band: Optional[NoiseBandGain] = None

    @property
    def all_specs_met(self) -> bool:
        """Every row met."""
        return all(r.met for r in self.rows)


def analyse_sampled(controller: DiscreteFilter, prefilter: DiscreteFilter, family: PlantFamily,
                    requirements: Sequence[Requirement], tracking: Optional[Tracking], frequency_rad_s,
                    continuous_rows: Sequence[TableRow] = (), box=None, noise_band_rad_s=None) -> SampledAnalysis:
    """Repeat the stability and frequency checks with C(z), F(z) and ZOH plants.

    Stability is checked from the poles of the sampled plants' closed loops. Each
    frequency row is the worse of the sampled plants' (exact hold equivalents) and,
    given the parameter ``box``, the worst case over the whole box with the hold's
    fundamental (C(e^{jwT}) e^{-jwT/2} sinc(wT/2) on P(jw); the aliases above
    Nyquist, which the samples carry, are left out there).

    Parameters
    ----------
    controller, prefilter : DiscreteFilter
    family : PlantFamily
        Rational plants.
    requirements : sequence of Requirement
    tracking : Tracking, optional
    frequency_rad_s : ndarray
        Dense grid; only frequencies below Nyquist are used.
    continuous_rows : sequence of TableRow
        The continuous analysis, to name what sampling breaks.
    box : UncertainPlant, optional
        The parameter box the family was sampled from.
    noise_band_rad_s : (float, float), optional
        The noise band stated in the spec; default from the sampled nominal loop's
        crossover to Nyquist.

    Returns
    -------
    SampledAnalysis
    """
    ts = controller.sample_time_s
    w = np.asarray(frequency_rad_s, dtype=float)
    w = w[w < np.pi / ts * (1 - 1e-9)]
    z = np.exp(1j * w * ts)
    plants = _zoh_plants(family, ts)
    P = np.array([np.polyval(n, z) / np.polyval(d, z) for (n, d), _ in plants])
    margins = spec_margins(w, P, controller.response(w), requirements, tracking, prefilter.response(w))
    radius = np.array([closed_loop_pole_radius(controller, realisation, ts) for _, realisation in plants])
    worst = int(np.argmax(radius))
    # Expressed like the continuous row: -ln|z|/T_s is the decay rate, 1/s.
    stable = bool(np.all(radius < 1))
    rows = [TableRow("closed_loop_stability", True, stable, float(-np.log(radius[worst]) / ts), "1/s",
                     worst_plant=worst)]
    over_box = {}
    if box is not None:
        from hydrosize.qft.certify import certify

        def respond(v):        # C(e^{jvT}) and the hold's fundamental
            return controller.response(v) * np.exp(-0.5j * v * ts) * np.sinc(0.5 * v * ts / np.pi)

        cert = certify(None, box, requirements, tracking, w, prefilter=prefilter, controller_response=respond)
        over_box = {spec.name: spec for spec in cert.specs}
    for m in margins:
        value, where, plant = m.worst
        parameters, method = (), "samples"
        spec = over_box.get(m.name)
        if spec is not None and spec.margin_db_refined < value:
            value, where, plant = spec.margin_db_refined, spec.frequency_rad_s_refined, -1
            parameters, method = tuple(map(float, spec.parameters_refined)), f"{cert.method}; the hold's fundamental"
        # As in the continuous analysis: no frequency-domain spec holds on an unstable loop.
        rows.append(TableRow(m.name, True, bool(value >= 0) and stable, value, "dB", where, worst_plant=plant,
                             worst_parameters=parameters, method=method))
    met_before = {r.spec for r in continuous_rows if r.met}
    broken = [r.spec for r in rows if not r.met and r.spec in met_before]
    nominal = family.nominal_index
    crossover = _crossings(w, controller.response(w)[None, :] * P[nominal:nominal + 1])[0][0]
    noise = measure_noise_band(controller.response, float(crossover), ts, noise_band_rad_s)
    return SampledAnalysis(rows, margins, w, radius, broken, noise)
