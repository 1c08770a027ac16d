"""Transfer-function fit to a frequency response (NAVFIT-style) and its time-domain check.

The model is ``(b_m s^m + ... + b_0) / (s^n + a_{n-1} s^{n-1} + ... + a_0)``,
optionally times ``e^(-s tau)``. Over the grid points inside the band
whose coherence reaches the threshold, it minimises CIFER's cost

    J = (20/n) sum W_g [ (|H|_dB - |T|_dB)^2 + 0.01745 (angle H - angle T)_deg^2 ],
    W_g = [1.58 (1 - exp(-gamma^2))]^2,

starting from a linear least-squares fit (Levy, iterated as
Sanathanan-Koerner) and refining with ``scipy.optimize.least_squares``.
Coefficient uncertainties come from the Jacobian of the weighted residuals
at the optimum (Cramer-Rao-style bounds and insensitivities, Tischler &
Remple 2012, ch. 11).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrosize.identify.frf import FrequencyResponse
from hydrosize.sim.metrics import theil_inequality

BOX_DECADES_FACTOR = 1e3
# The minimum-phase fit is kept while its J is within this factor (plus the slack) of the free fit's.
MINIMUM_PHASE_COST_RATIO = 2.0
MINIMUM_PHASE_COST_SLACK = 1.0
PHASE_WEIGHT = 0.01745  # W_p: 1 deg of phase error costs as much as 0.132 dB of magnitude error


def coherence_weight(coherence):
    """W_gamma = [1.58 (1 - exp(-gamma^2))]^2, the coherence weighting of J."""
    return (1.58 * (1 - np.exp(-np.asarray(coherence, dtype=float)))) ** 2


def coefficient_names(numerator_order: int, denominator_order: int) -> list[str]:
    """Names of the free coefficients, highest power first: b1, b0, a1, a0 for 1/2."""
    return ([f"b{k}" for k in range(numerator_order, -1, -1)]
            + [f"a{k}" for k in range(denominator_order - 1, -1, -1)])


@dataclass
class TransferFunctionFit:
    """A fitted transfer function and how well the data determine it.

    Attributes
    ----------
    num, den : ndarray
        Coefficients, highest power first; ``den[0] == 1``.
    delay_s : float
        Fitted pure delay (0 unless asked for), s.
    cost : float
        CIFER's J over the fitted points.
    names : list of str
        Free coefficients (see :func:`coefficient_names`), then ``tau`` if fitted.
    values : ndarray
        Their values, in ``names`` order.
    cramer_rao : ndarray
        Cramer-Rao-style bound of each, ``sqrt((H^-1)_ii)`` with ``H = 2 J_r^T J_r``
        the Gauss-Newton Hessian of J (CIFER's definition: the change that
        raises J by about 1/2 when the other coefficients follow).
    insensitivity : ndarray
        ``1/sqrt(H_ii)``: the same with the others held fixed.
    insensitive : ndarray of bool
        Coefficients the band does not determine (a bound beyond the thresholds).
    omega_rad_s : ndarray
        Frequencies used in the fit, rad/s.
    n_points : int
        How many.
    success : bool
        The refinement converged.
    message : str
        The optimiser's message.
    """

    num: np.ndarray
    den: np.ndarray
    delay_s: float
    cost: float
    names: list
    values: np.ndarray
    cramer_rao: np.ndarray
    insensitivity: np.ndarray
    insensitive: np.ndarray
    omega_rad_s: np.ndarray
    n_points: int
    success: bool = True
    message: str = ""
    band_rad_s: tuple = field(default=(0.37, 7.5))

    @property
    def cramer_rao_percent(self) -> np.ndarray:
        """Cramer-Rao-style bounds as % of each coefficient."""
        return 100 * self.cramer_rao / np.maximum(np.abs(self.values), 1e-300)

    @property
    def insensitivity_percent(self) -> np.ndarray:
        """Insensitivities as % of each coefficient."""
        return 100 * self.insensitivity / np.maximum(np.abs(self.values), 1e-300)

    def response(self, omega_rad_s) -> np.ndarray:
        """The fitted model's frequency response at ``omega_rad_s``."""
        return model_response(self.num, self.den, self.delay_s, omega_rad_s)

    def transfer_function(self):
        """The rational part as a :class:`control.TransferFunction` (the delay is left out)."""
        import control

        return control.tf(self.num, self.den)


def model_response(num, den, delay_s, omega_rad_s):
    """``N(jw)/D(jw) e^(-jw tau)``."""
    s = 1j * np.asarray(omega_rad_s, dtype=float)
    return np.polyval(num, s) / np.polyval(den, s) * np.exp(-s * delay_s)


def _split(p, m, n):
    num = p[:m + 1]
    den = np.concatenate([[1.0], p[m + 1:m + 1 + n]])
    delay = p[m + 1 + n] if p.size > m + 1 + n else 0.0
    return num, den, delay


def levy_sk(omega_rad_s, H, weight, numerator_order, denominator_order, iterations=10):
    """Linear least-squares start: Levy, iterated as Sanathanan-Koerner.

    Frequencies are scaled by their geometric mean for conditioning.

    Parameters
    ----------
    omega_rad_s : ndarray
        Frequencies, rad/s.
    H : ndarray of complex
        Measured response.
    weight : ndarray
        Per-point weights (the coherence weighting).
    numerator_order, denominator_order : int
        Orders m and n.
    iterations : int
        Sanathanan-Koerner iterations after the first (Levy) solve.

    Returns
    -------
    num, den : ndarray
        Highest power first, ``den[0] == 1``.
    """
    m, n = numerator_order, denominator_order
    w0 = float(np.exp(np.mean(np.log(omega_rad_s))))
    s = 1j * omega_rad_s / w0
    # N(s) - H D'(s) = H s^n with D = s^n + D'; unknowns b_m..b_0, a_{n-1}..a_0.
    columns = [s ** k for k in range(m, -1, -1)] + [-H * s ** k for k in range(n - 1, -1, -1)]
    A = np.stack(columns, axis=1)
    rhs = H * s ** n
    sk = np.ones_like(omega_rad_s)
    x = np.zeros(m + 1 + n)
    for _ in range(iterations + 1):
        w = np.sqrt(weight) * sk
        # Scale each point by its own |H| too, so the fit is relative (as J in dB is).
        w = w / np.maximum(np.abs(H), 1e-300)
        Aw, bw = A * w[:, None], rhs * w
        x, *_ = np.linalg.lstsq(np.vstack([Aw.real, Aw.imag]), np.concatenate([bw.real, bw.imag]), rcond=None)
        den_scaled = np.concatenate([[1.0], x[m + 1:]])
        sk = 1.0 / np.maximum(np.abs(np.polyval(den_scaled, s)), 1e-300)
    # Undo the frequency scaling: b_k w0^(n-k), a_k w0^(n-k).
    num = x[:m + 1] * w0 ** (n - np.arange(m, -1, -1))
    den = np.concatenate([[1.0], x[m + 1:] * w0 ** (n - np.arange(n - 1, -1, -1))])
    return num, den


def _residuals(p, m, n, omega, H, weight):
    num, den, delay = _split(p, m, n)
    T = model_response(num, den, delay, omega)
    magnitude = 20 * np.log10(np.abs(H) / np.maximum(np.abs(T), 1e-300))
    phase = np.degrees(np.angle(H / T))  # wrapped to +-180 deg
    scale = np.sqrt(20.0 / omega.size * weight)
    return np.concatenate([scale * magnitude, scale * np.sqrt(PHASE_WEIGHT) * phase])


# A frequency where the input's spectrum is below this fraction of its peak in the band
# (-20 dB) was not excited: it is left out whatever the coherence says. A chirp cut at
# 35 s (it had reached 2.6 rad/s of a 0.37-7.5 rad/s sweep) kept a coherence of 1 up to
# 7.5 rad/s from the windows' leakage, and its fit was off by +207 % in b1.
EXCITED_FRACTION = 1e-2


def excited(frf: FrequencyResponse, band_rad_s=(0.37, 7.5)) -> np.ndarray:
    """Mask of the grid points the input excited: G_uu at least :data:`EXCITED_FRACTION`
    of its peak inside the band."""
    w = frf.omega_rad_s
    in_band = (w >= band_rad_s[0]) & (w <= band_rad_s[1]) & np.isfinite(frf.G_uu)
    if not in_band.any():
        return np.zeros(w.size, dtype=bool)
    return np.nan_to_num(frf.G_uu, nan=0.0) >= EXCITED_FRACTION * np.max(frf.G_uu[in_band])


def fit_points(frf: FrequencyResponse, band_rad_s=(0.37, 7.5), coherence_min=0.6):
    """Mask of the grid points the fit uses: inside the band, excited by the input
    (:func:`excited`), coherence at or above the threshold."""
    w = frf.omega_rad_s
    return (w >= band_rad_s[0]) & (w <= band_rad_s[1]) & (frf.coherence >= coherence_min) & np.isfinite(frf.H) \
        & (np.abs(frf.H) > 0) & excited(frf, band_rad_s)


def fit_transfer_function(frf: FrequencyResponse, numerator_order=1, denominator_order=2, band_rad_s=(0.37, 7.5),
                          coherence_min=0.6, fit_delay=False, max_delay_s=0.5, max_cramer_rao_percent=20.0,
                          max_insensitivity_percent=10.0, minimum_phase=True) -> TransferFunctionFit:
    """Fit a transfer function to a frequency response by minimising CIFER's J.

    Parameters
    ----------
    frf : FrequencyResponse
        The estimate (see :func:`hydrosize.identify.frf.estimate_frf`).
    numerator_order, denominator_order : int
        Orders; 1/2 is the thesis's TF1/TF2 (eqs. 6.12, 6.64).
    band_rad_s : (float, float)
        Fit band, rad/s.
    coherence_min : float
        Points with lower coherence are left out.
    fit_delay : bool
        Also fit a delay in ``[0, max_delay_s]``.
    max_delay_s : float
        Upper bound of the delay, s.
    max_cramer_rao_percent, max_insensitivity_percent : float
        A coefficient whose bound exceeds either threshold is marked
        insensitive (not determined by the data in the band).
    minimum_phase : bool
        Prefer a fit whose numerator coefficients share one sign (either):
        no zero in the right half-plane up to second order (necessary only
        above it). A pole and a zero below the band that nearly cancel
        otherwise come back with the zero across the axis. The free fit is
        kept, and its ``message`` says so, where it is much better
        (:data:`MINIMUM_PHASE_COST_RATIO`): data that are not minimum phase.

    Returns
    -------
    TransferFunctionFit
        With ``n_points == 0`` and NaN coefficients if no point qualifies.
    """
    from scipy.optimize import least_squares

    m, n = int(numerator_order), int(denominator_order)
    names = coefficient_names(m, n) + (["tau"] if fit_delay else [])
    mask = fit_points(frf, band_rad_s, coherence_min)
    omega, H = frf.omega_rad_s[mask], frf.H[mask]
    weight = coherence_weight(frf.coherence[mask])
    n_free = len(names)
    if omega.size < n_free + 1:
        nan = np.full(n_free, np.nan)
        return TransferFunctionFit(num=np.full(m + 1, np.nan), den=np.full(n + 1, np.nan), delay_s=0.0, cost=np.nan,
                                   names=names, values=nan, cramer_rao=nan, insensitivity=nan,
                                   insensitive=np.ones(n_free, bool), omega_rad_s=omega, n_points=int(omega.size),
                                   success=False, message=f"only {omega.size} coherent points in the band",
                                   band_rad_s=tuple(band_rad_s))
    # Two linear starts: Levy alone, and iterated as Sanathanan-Koerner (which
    # is better on most plants but can wander off when a pole and zero nearly
    # cancel); each is refined and the lower J wins.
    rational = [np.concatenate([nu, de[1:]]) for nu, de in
                (levy_sk(omega, H, weight, m, n, iterations=k) for k in (0, 10))]
    size = np.max(np.abs(np.vstack(rational)), axis=0)
    # A box of three decades around the linear starts: when a pole and a zero
    # above (or below) the band nearly cancel, J is flat along a direction that
    # scales every coefficient without end; the box stops that drift, and a
    # coefficient that ends on its edge is reported as not determined.
    limit = BOX_DECADES_FACTOR * np.maximum(size, 1e-6 * np.max(size))
    lower, upper = -limit, limit.copy()
    # Denominator coefficients stay non-negative: necessary for a stable plant
    # (sufficient up to second order); the velocity response of the actuator is stable.
    lower[m + 1:] = 0.0
    starts = []
    for p0 in rational:
        flipped = p0.copy()  # the same start with physical signs
        flipped[m + 1:] = np.abs(flipped[m + 1:])
        starts += [p0, flipped]
    if fit_delay:
        lower, upper = np.append(lower, 0.0), np.append(upper, max_delay_s)
        tau0 = []
        for p0 in rational:
            # Start the delay from the phase the rational start leaves unexplained.
            num0, den0, _ = _split(p0, m, n)
            extra = np.unwrap(np.angle(H / model_response(num0, den0, 0.0, omega)))
            tau0.append(float(np.clip(-np.polyfit(omega, extra, 1)[0], 0.0, max_delay_s)))
        starts = [np.append(p0, tau0[i // 2]) for i, p0 in enumerate(starts)]

    def refine(starts, lower, upper):
        best = None
        for p0 in starts:
            p0 = np.clip(p0, lower + 1e-9 * (upper - lower), upper - 1e-9 * (upper - lower))
            result = least_squares(_residuals, p0, args=(m, n, omega, H, weight), bounds=(lower, upper),
                                   method="trf", x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12,
                                   max_nfev=2000)
            if best is None or result.cost < best.cost:
                best = result
        return best

    best = refine(starts, lower, upper)
    note = ""
    signs_held = False
    if minimum_phase:
        # Both signs of the gain, the numerator's coefficients all of that sign (the linear
        # start's leading coefficient can have either sign when it is near zero).
        constrained = []
        for sign in (1.0, -1.0):
            lo, hi = lower.copy(), upper.copy()
            if sign > 0:
                lo[:m + 1] = 0.0
            else:
                hi[:m + 1] = 0.0
            signed = [np.concatenate([sign * np.abs(p0[:m + 1]), p0[m + 1:]]) for p0 in starts]
            constrained.append((refine(signed, lo, hi), lo, hi))
        mp, mp_lower, mp_upper = min(constrained, key=lambda item: item[0].cost)
        # Keep the minimum-phase fit unless the data plainly are not minimum phase (a delay
        # left out, a zero across the axis inside the band).
        if 2 * mp.cost <= MINIMUM_PHASE_COST_RATIO * 2 * best.cost + MINIMUM_PHASE_COST_SLACK:
            best, lower, upper = mp, mp_lower, mp_upper
            signs_held = True
        else:
            note = (f"; not minimum phase in the band (J {2 * mp.cost:.3g} with the numerator's signs held, "
                    f"{2 * best.cost:.3g} free): the free fit is kept")
    p = best.x
    residual = best.fun
    cost = float(residual @ residual)
    jac = best.jac
    # CIFER's bounds (Tischler & Remple 2012, sec. 11.6): from the Gauss-Newton
    # Hessian of J, H = 2 J_r^T J_r; Cramer-Rao bound sqrt((H^-1)_ii) (the
    # correlated spread), insensitivity 1/sqrt(H_ii) (one coefficient alone).
    hessian = 2.0 * (jac.T @ jac)
    covariance = np.linalg.pinv(hessian, rcond=1e-15)
    cramer_rao = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    insensitivity = 1.0 / np.sqrt(np.maximum(np.diag(hessian), 1e-300))
    magnitude = np.maximum(np.abs(p), 1e-300)
    on_edge = np.isclose(np.abs(p), np.abs(upper), rtol=1e-3) & np.isfinite(upper)
    if signs_held:
        # A numerator coefficient pinned at zero by the minimum-phase box is the box's value, not the data's.
        on_edge[:m + 1] |= np.abs(p[:m + 1]) <= 1e-9 * np.max(size)
    on_edge[m + 1 + n:] = False  # a delay at zero is an answer, not a failure
    insensitive = (100 * cramer_rao / magnitude > max_cramer_rao_percent) | \
                  (100 * insensitivity / magnitude > max_insensitivity_percent) | on_edge
    num, den, delay = _split(p, m, n)
    return TransferFunctionFit(num=num, den=den, delay_s=float(delay), cost=cost, names=names, values=p.copy(),
                               cramer_rao=cramer_rao, insensitivity=insensitivity, insensitive=insensitive,
                               omega_rad_s=omega, n_points=int(omega.size), success=bool(best.success),
                               message=str(best.message) + note, band_rad_s=tuple(band_rad_s))


@dataclass
class TimeDomainCheck:
    """The fit driven by the measured input, against the measured output.

    Attributes
    ----------
    t_s : ndarray
        Time, s.
    y : ndarray
        Measured output with its mean removed, m/s.
    y_hat : ndarray
        Predicted output with its mean removed, m/s.
    tic : float
        Theil inequality coefficient rms(y - y_hat)/(rms y + rms y_hat).
    """

    t_s: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    tic: float


def time_domain_check(fit: TransferFunctionFit, t_s, u, y) -> TimeDomainCheck:
    """Simulate the fit (delay included) under the measured input and compare.

    Both outputs have their means removed: a linear model has no place for
    the velocity offset of a drifting actuator (configuration 1's bias force).

    Parameters
    ----------
    fit : TransferFunctionFit
    t_s, u, y : ndarray
        The record: uniform time (s), input (V), output (m/s).

    Returns
    -------
    TimeDomainCheck
    """
    from scipy import signal as sps

    t_s, u, y = (np.asarray(a, dtype=float) for a in (t_s, u, y))
    if not np.all(np.isfinite(fit.num)):
        return TimeDomainCheck(t_s=t_s, y=y - y.mean(), y_hat=np.full_like(y, np.nan), tic=float("nan"))
    dt = float(np.median(np.diff(t_s)))
    shift = int(round(fit.delay_s / dt))
    driven = np.concatenate([np.full(shift, u[0]), u[:u.size - shift]]) if shift else u
    # First-order hold, as the record is a sampled continuous signal; lfilter
    # runs in C (dlsim loops in Python).
    numd, dend, _ = sps.cont2discrete((fit.num, fit.den), dt, method="foh")
    y_hat = sps.lfilter(np.ravel(numd), dend, driven)
    if not np.all(np.isfinite(y_hat)) or np.max(np.abs(y_hat)) > 1e6 * max(np.max(np.abs(y)), 1e-300):
        # an unstable fit: no match at all
        return TimeDomainCheck(t_s=t_s, y=y - y.mean(), y_hat=y_hat, tic=1.0)
    y0, y1 = y - y.mean(), y_hat - y_hat.mean()
    return TimeDomainCheck(t_s=t_s, y=y0, y_hat=y1, tic=theil_inequality(y0, y1))
