"""Loop shaping: score a controller against the bounds, and search a fixed
controller structure for the least high-frequency gain that meets them.

The search minimises hf_gain_db + penalty, where the penalty is the dB depth
of the nominal loop inside each design frequency's bound (computed exactly at
the loop's own phase) plus a large term if the nominal closed loop is
unstable: global searches (scipy's differential evolution from several seeds)
then Nelder-Mead polishes. Then the loop is checked on a dense grid and a denser
plant set; the worst frequency and plant found are added to the design set and
the search is repeated (cutting planes) until the check passes.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
from scipy import optimize

from hydrosize.lti import PlantFamily, Zpk
from hydrosize.qft.analysis import max_real_pole, spec_margins
from hydrosize.qft.bounds import MarginEvaluator, compute_bounds
from hydrosize.qft.requirements import Requirement, Tracking
from hydrosize.qft.templates import Template, compute_template


@dataclass(frozen=True)
class ControllerStructure:
    """The controller's structure for the automatic search.

    Attributes
    ----------
    integrators : int
    real_zeros, real_poles : int
    complex_zero_pairs, complex_pole_pairs : int
    """

    integrators: int = 1
    real_zeros: int = 2
    real_poles: int = 2
    complex_zero_pairs: int = 0
    complex_pole_pairs: int = 0

    @property
    def size(self) -> int:
        """Number of search variables."""
        return 1 + self.real_zeros + self.real_poles + 2 * (self.complex_zero_pairs + self.complex_pole_pairs)

    def controller(self, x) -> Zpk:
        """Decode search variables (log10 gain, log10 corners, zetas) into a :class:`Zpk`."""
        x = np.asarray(x, dtype=float)
        i = 1
        zeros = tuple(10 ** x[i:i + self.real_zeros]); i += self.real_zeros
        poles = tuple(10 ** x[i:i + self.real_poles]); i += self.real_poles
        cz = tuple((10 ** x[i + 2 * j], x[i + 2 * j + 1]) for j in range(self.complex_zero_pairs))
        i += 2 * self.complex_zero_pairs
        cp = tuple((10 ** x[i + 2 * j], x[i + 2 * j + 1]) for j in range(self.complex_pole_pairs))
        return Zpk(float(10 ** x[0]), tuple(sorted(zeros)), tuple(sorted(poles)), cz, cp, self.integrators)

    def search_box(self, corner_range_rad_s, gain_range=(1e-3, 1e12)):
        """Bounds of the search variables."""
        lo, hi = np.log10(corner_range_rad_s)
        box = [tuple(np.log10(gain_range))] + [(lo, hi)] * (self.real_zeros + self.real_poles)
        box += [(lo, hi), (0.05, 1.5)] * (self.complex_zero_pairs + self.complex_pole_pairs)
        return box


def bound_margins_db(controller: Zpk, template: Template, requirements, tracking=None,
                     tracking_slack_fraction: float = 0.0, tracking_index=None) -> dict:
    """Margin of the nominal loop from each spec's bound at each design frequency.

    The bounds are computed exactly at the nominal loop's own phase (no phase grid).

    Parameters
    ----------
    controller : Zpk
    template : Template
    requirements : sequence of Requirement
    tracking : Tracking, optional
    tracking_slack_fraction : float
    tracking_index : list of ndarray, optional

    Returns
    -------
    dict of str -> ndarray, shape (K,)
        dB; negative inside the bound (inf: no bound at that phase).
    """
    loop = controller.response(template.frequency_rad_s) * template.nominal
    phase = np.degrees(np.angle(loop))[:, None]
    bounds = compute_bounds(template, requirements, tracking, phase_deg=phase,
                            tracking_slack_fraction=tracking_slack_fraction, tracking_index=tracking_index)
    m_db = 20 * np.log10(np.abs(loop))[:, None]
    return {name: b.margin_db(m_db)[:, 0] for name, b in bounds.per_spec.items()}


@dataclass
class AutoDesign:
    """The result of the automatic loop shaping.

    Attributes
    ----------
    controller : Zpk
    structure : ControllerStructure
    design_frequency_rad_s : ndarray
        Final design frequencies (the initial set plus the cuts added).
    added_plants : int
        Plants added to the template by the cuts.
    bound_margins_db : dict of str -> ndarray
        Each spec's margin at the design frequencies.
    rounds : int
    wall_time_s : float
    converged : bool
        The dense check passed.
    """

    controller: Zpk
    structure: ControllerStructure
    design_frequency_rad_s: np.ndarray
    added_plants: int
    bound_margins_db: dict
    rounds: int
    wall_time_s: float
    converged: bool


def _penalty(margins: dict, required_db: float) -> float:
    total = 0.0
    for m in margins.values():
        short = np.maximum(required_db - np.where(np.isfinite(m), m, 1e9), 0.0)
        total += float(np.sum(short) + np.sum(short ** 2))
    return total


def auto_design(family: PlantFamily, design_frequency_rad_s, requirements: Sequence[Requirement],
                tracking: Optional[Tracking] = None, structure: ControllerStructure = ControllerStructure(),
                check_family: Optional[PlantFamily] = None, check_frequency_rad_s=None,
                corner_range_rad_s=(1e-3, 1e5), margin_db: float = 0.2, tracking_slack_fraction: float = 0.15,
                max_rounds: int = 6, seed: int = 0, maxiter: int = 150, restarts: int = 3,
                verbose: bool = False) -> AutoDesign:
    """Search ``structure`` for the least high-frequency gain meeting every bound.

    Parameters
    ----------
    family : PlantFamily
        Design plants (the template's); must be rational (nominal stability is checked from poles).
    design_frequency_rad_s : array_like
        Initial design frequencies, rad/s.
    requirements : sequence of Requirement
    tracking : Tracking, optional
    structure : ControllerStructure
    check_family : PlantFamily, optional
        The denser plant set of the dense check (default ``family``).
    check_frequency_rad_s : array_like, optional
        Dense check grid (default 400 log-spaced points around the design set).
    corner_range_rad_s : (float, float)
        Range of every searched pole, zero and natural frequency.
    margin_db : float
        Clearance demanded from every bound, dB.
    tracking_slack_fraction : float
        Fraction of the tracking spread (dB) left to the prefilter.
    max_rounds : int
        Cutting-plane rounds.
    seed : int
        Seed of the global search.
    maxiter : int
        Generations of the global search in the first round.
    restarts : int
        Independent global searches (seeds) in the first round.
    verbose : bool
        Print one line per round.

    Returns
    -------
    AutoDesign
    """
    start = time.perf_counter()
    check_family = check_family or family
    freqs = np.sort(np.asarray(design_frequency_rad_s, dtype=float))
    if check_frequency_rad_s is None:
        check_frequency_rad_s = np.geomspace(freqs.min() / 10, freqs.max() * 10, 400)
    check_w = np.asarray(check_frequency_rad_s, dtype=float)
    check_p = check_family.response(check_w)
    num_p0 = np.trim_zeros(family.num[family.nominal_index], "f")
    den_p0 = family.den[family.nominal_index]
    design_family = family
    box = structure.search_box(corner_range_rad_s)
    best_x = None
    rounds = 0
    converged = False
    template = None
    for rounds in range(1, max_rounds + 1):
        template = compute_template(design_family, freqs)
        evaluator = MarginEvaluator(template, requirements, tracking, tracking_slack_fraction)
        s_k = 1j * template.frequency_rad_s
        p0 = template.nominal

        def cost(x):
            g = structure.controller(x)
            num_g, den_g = g.num_den()
            loop = np.polyval(num_g, s_k) / np.polyval(den_g, s_k) * p0
            m = evaluator.fast_margins(loop)
            penalty = _penalty(m, margin_db)
            if penalty > 10.0:
                # Far from feasible: skip the pole check.
                return g.hf_gain_db + 100.0 * penalty + 1e3
            char = np.polyadd(np.convolve(den_g, den_p0), np.convolve(num_g, num_p0))
            unstable = np.roots(char).real.max()
            stab = 0.0 if unstable < 0 else 1e3 + 1e3 * np.log1p(unstable)
            return g.hf_gain_db + 100.0 * penalty + stab

        # Every round searches globally again (the cuts can make the last optimum
        # infeasible far from any nearby fix), seeded with the last optimum; the
        # first round restarts from several seeds; the last optimum is also
        # polished locally; the cheapest candidate wins.
        starts = []
        for restart in range(restarts if best_x is None else 1):
            result = optimize.differential_evolution(cost, box, seed=seed + 1000 * restart + rounds, popsize=15,
                                                     tol=1e-3, maxiter=maxiter if best_x is None else maxiter // 3,
                                                     polish=False, init="sobol", x0=best_x)
            starts.append(result.x)
        if best_x is not None:
            starts.append(best_x)
        candidates = []
        for x in starts:
            for _ in range(2):
                x = optimize.minimize(cost, x, method="Nelder-Mead", bounds=box,
                                      options={"xatol": 1e-6, "fatol": 1e-6, "maxiter": 3000, "maxfev": 3000}).x
            candidates.append((cost(x), tuple(x)))
        best_x = np.array(min(candidates)[1])
        g = structure.controller(best_x)
        if verbose:
            print(f"round {rounds}: cost {cost(best_x):.4g}, {g.describe()}, {len(freqs)} frequencies, "
                  f"{design_family.size} plants")
        margins = spec_margins(check_w, check_p, g.response(check_w), requirements, tracking,
                               tracking_slack_fraction=tracking_slack_fraction * 0.5)
        worst = [(m.worst, m.name) for m in margins]
        stable = max_real_pole(g, check_family) < 0
        failing = [(w, name) for w, name in worst if w[0] < 0]
        if not failing and np.all(stable):
            converged = True
            break
        for spec in margins:
            # Cut at every local minimum of a failing margin (not just the worst one).
            m = np.where(np.isnan(spec.margin_db), np.inf, spec.margin_db)
            interior = np.r_[True, m[1:] <= m[:-1]] & np.r_[m[:-1] <= m[1:], True]
            for k in np.flatnonzero(interior & (m < 0))[:4]:
                freqs = np.unique(np.append(freqs, spec.frequency_rad_s[k]))
                design_family = design_family.merged(check_family.take([spec.worst_plant[k]]))
        if not np.all(stable):
            bad = int(np.flatnonzero(~stable)[0])
            design_family = design_family.merged(check_family.take([bad]))
    g = structure.controller(best_x)
    final = bound_margins_db(g, compute_template(design_family, freqs), requirements, tracking,
                             tracking_slack_fraction)
    return AutoDesign(g, structure, freqs, design_family.size - family.size, final, rounds,
                      time.perf_counter() - start, converged)
