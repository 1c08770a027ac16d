"""Transfer-function fit to a frequency response (NAVFIT-style) and its time-domain check.

The model is ``(b_m s^m + ... + b_0) / (s^n + a_{n-1} s^{n-1} + ... + a_0)``,
optionally times ``e^(-s tau)``. Over the grid points inside the band
whose coherence reaches the threshold, it minimises CIFER's cost

    J = (20/n) sum W_g [ (|H|_dB - |T|_dB)^2 + 0.01745 (angle H - angle T)_deg^2 ],
    W_g = [1.58 (1 - exp(-gamma^2))]^2,

starting from a linear least-squares fit (Levy, iterated as
Sanathanan-Koerner) and refining with ``scipy.optimize.least_squares``.

Two kinds of uncertainty. CIFER's Cramer-Rao-style bounds and
insensitivities (Tischler & Remple 2012, ch. 11) come from the Jacobian of
J alone: they describe the band, not the noise, and are kept as
diagnostics. The intervals that flag a coefficient
(:func:`coefficient_intervals`) come from the record: the fit's residual
in the time domain is the noise (and whatever the model leaves out), and
its spectrum is propagated to the coefficients through the estimate's
first-order response to the output (the frequency response is linear in
the output once its composite weights are held; the fit is linearised at
its optimum).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrosize.identify.frf import FrequencyResponse
from hydrosize.sim.metrics import theil_inequality

__all__ = ["BOX_DECADES_FACTOR", "EXCITED_FRACTION", "INTERVAL_Z", "MINIMUM_PHASE_COST_RATIO",
           "MINIMUM_PHASE_COST_SLACK", "PHASE_WEIGHT", "WELCH_SEGMENT", "coefficient_intervals",
           "coefficient_names", "coherence_weight", "debiased", "excited", "fit_points",
           "fit_transfer_function", "identify_response", "levy_sk", "model_response", "noise_covariance",
           "refit", "time_domain_check", "TimeDomainCheck", "TransferFunctionFit"]

BOX_DECADES_FACTOR = 1e3
# The minimum-phase fit is kept while its J is within this factor (plus the slack) of the free fit's.
MINIMUM_PHASE_COST_RATIO = 2.0
MINIMUM_PHASE_COST_SLACK = 1.0
PHASE_WEIGHT = 0.01745  # W_p: 1 deg of phase error costs as much as 0.132 dB of magnitude error
INTERVAL_Z = 1.959963984540054  # the normal quantile of a two-sided 95 % interval
# Samples per Welch segment of the residual's spectrum: about 70 averages on a 70 s chirp
# decimated to 60 Hz (12 % scatter per bin; 256 gave 25 %, which the intervals inherited).
WELCH_SEGMENT = 128


def coherence_weight(coherence):
    """W_gamma = [1.58 (1 - exp(-gamma^2))]^2, the coherence weighting of J.

    Parameters
    ----------
    coherence : array_like
        Magnitude-squared coherence gamma^2 (0-1) of each point, as
        :attr:`FrequencyResponse.coherence <hydrosize.identify.frf.FrequencyResponse.coherence>`.
    """
    return (1.58 * (1 - np.exp(-np.asarray(coherence, dtype=float)))) ** 2


def coefficient_names(numerator_order: int, denominator_order: int) -> list[str]:
    """Names of the free coefficients, highest power first: b1, b0, a1, a0 for 1/2.

    Parameters
    ----------
    numerator_order, denominator_order : int
        Orders m and n of the model (the denominator is monic, so its leading coefficient is not free).
    """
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
        Coefficients the data do not determine: the 95 % interval wider than
        the threshold (:func:`coefficient_intervals`), or the value on the
        search box's edge. Before intervals are computed, only the edge.
    standard_error : ndarray
        Standard error of each coefficient from the record's noise (NaN
        until :func:`coefficient_intervals`).
    omega_rad_s : ndarray
        Frequencies used in the fit, rad/s.
    n_points : int
        How many.
    success : bool
        The refinement converged.
    message : str
        The optimiser's message.
    band_rad_s : (float, float)
        The fit band (lower, upper), rad/s.
    on_edge : ndarray of bool
        Coefficients whose value lies on the search box's edge (default none; a delay at zero is
        never on the edge).
    point_index : ndarray of int or None
        Indices, into the frequency response's grid, of the fitted points (None for a fit read
        back from an artefact, or with no point in the band). Not stored in the artefact.
    jacobian : ndarray or None
        Jacobian of the weighted dB and degree residuals at the optimum, shape
        ``(2 n_points, len(names))``, for the intervals (None as ``point_index``). Not stored
        in the artefact.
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
    standard_error: np.ndarray = None
    on_edge: np.ndarray = None
    # The linearisation at the optimum, for the intervals: which grid points were fitted
    # and the weighted residuals' Jacobian. Not stored in the artefact.
    point_index: np.ndarray = field(default=None, repr=False)
    jacobian: np.ndarray = field(default=None, repr=False)

    def __post_init__(self):
        if self.standard_error is None:
            self.standard_error = np.full(len(self.names), np.nan)
        if self.on_edge is None:
            self.on_edge = np.zeros(len(self.names), dtype=bool)

    @property
    def interval_95(self) -> np.ndarray:
        """``(n, 2)``: each coefficient's 95 % interval, value -/+ 1.96 standard errors."""
        half = INTERVAL_Z * self.standard_error
        return np.column_stack([self.values - half, self.values + half])

    @property
    def interval_percent(self) -> np.ndarray:
        """Half-width of the 95 % interval as % of each coefficient."""
        return 100 * INTERVAL_Z * self.standard_error / np.maximum(np.abs(self.values), 1e-300)

    @property
    def cramer_rao_percent(self) -> np.ndarray:
        """Cramer-Rao-style bounds as % of each coefficient."""
        return 100 * self.cramer_rao / np.maximum(np.abs(self.values), 1e-300)

    @property
    def insensitivity_percent(self) -> np.ndarray:
        """Insensitivities as % of each coefficient."""
        return 100 * self.insensitivity / np.maximum(np.abs(self.values), 1e-300)

    def response(self, omega_rad_s) -> np.ndarray:
        """The fitted model's frequency response at ``omega_rad_s``.

        Parameters
        ----------
        omega_rad_s : array_like
            Frequencies, rad/s.
        """
        return model_response(self.num, self.den, self.delay_s, omega_rad_s)

    def transfer_function(self):
        """The rational part as a :class:`control.TransferFunction` (the delay is left out)."""
        import control

        return control.tf(self.num, self.den)


def model_response(num, den, delay_s, omega_rad_s):
    """``N(jw)/D(jw) e^(-jw tau)``.

    Parameters
    ----------
    num, den : array_like
        Numerator and denominator coefficients, highest power first.
    delay_s : float
        Pure delay tau, s.
    omega_rad_s : array_like
        Frequencies, rad/s.
    """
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
    of its peak inside the band.

    Parameters
    ----------
    frf : FrequencyResponse
        The estimate; its ``G_uu`` is compared.
    band_rad_s : (float, float)
        The band (lower, upper) whose peak of G_uu sets the threshold, rad/s. No grid point
        inside it: nothing is excited.
    """
    w = frf.omega_rad_s
    in_band = (w >= band_rad_s[0]) & (w <= band_rad_s[1]) & np.isfinite(frf.G_uu)
    if not in_band.any():
        return np.zeros(w.size, dtype=bool)
    return np.nan_to_num(frf.G_uu, nan=0.0) >= EXCITED_FRACTION * np.max(frf.G_uu[in_band])


def _on_box_edge(p, lower, upper) -> np.ndarray:
    """Coefficients at an edge of the three-decade box (not at a sign bound of zero)."""
    at_upper = np.isclose(p, upper, rtol=1e-3) & np.isfinite(upper) & (upper != 0)
    at_lower = np.isclose(p, lower, rtol=1e-3) & np.isfinite(lower) & (lower != 0)
    return at_upper | at_lower


def fit_points(frf: FrequencyResponse, band_rad_s=(0.37, 7.5), coherence_min=0.6):
    """Mask of the grid points the fit uses: inside the band, excited by the input
    (:func:`excited`), coherence at or above the threshold.

    Parameters
    ----------
    frf : FrequencyResponse
        The estimate; points where ``H`` is zero or not finite are left out too.
    band_rad_s : (float, float)
        Fit band (lower, upper), rad/s.
    coherence_min : float
        Coherence (gamma^2) threshold.
    """
    w = frf.omega_rad_s
    return (w >= band_rad_s[0]) & (w <= band_rad_s[1]) & (frf.coherence >= coherence_min) & np.isfinite(frf.H) \
        & (np.abs(frf.H) > 0) & excited(frf, band_rad_s)


def fit_transfer_function(frf: FrequencyResponse, numerator_order=1, denominator_order=2, band_rad_s=(0.37, 7.5),
                          coherence_min=0.6, fit_delay=False, max_delay_s=0.5,
                          minimum_phase=True) -> TransferFunctionFit:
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
    on_edge = _on_box_edge(p, lower, upper)
    if signs_held:
        # A numerator coefficient pinned at zero by the minimum-phase box is the box's value, not the data's.
        on_edge[:m + 1] |= np.abs(p[:m + 1]) <= 1e-9 * np.max(size)
    on_edge[m + 1 + n:] = False  # a delay at zero is an answer, not a failure
    num, den, delay = _split(p, m, n)
    return TransferFunctionFit(num=num, den=den, delay_s=float(delay), cost=cost, names=names, values=p.copy(),
                               cramer_rao=cramer_rao, insensitivity=insensitivity, insensitive=on_edge.copy(),
                               omega_rad_s=omega, n_points=int(omega.size), success=bool(best.success),
                               message=str(best.message) + note, band_rad_s=tuple(band_rad_s), on_edge=on_edge,
                               point_index=np.flatnonzero(mask), jacobian=jac)


def noise_covariance(sensitivity, noise, dt_s=1.0) -> np.ndarray:
    """Covariance of ``sensitivity @ e`` for stationary noise ``e`` shaped like ``noise``.

    Parameters
    ----------
    sensitivity : ndarray
        ``(p, N)`` real: each row maps the ``N`` noise samples to one quantity.
    noise : ndarray
        A record of the noise (``N`` samples); its Welch spectrum stands for the noise's.
    dt_s : float
        Sample interval (only the spectrum's shape across the samples matters).

    Returns
    -------
    ndarray
        ``(p, p)``: ``(1/N) sum_m K_m S_m K_m^H`` over the DFT bins, ``S_m`` the two-sided
        density; for white noise of variance s^2, ``s^2 K K^T``.
    """
    from scipy import signal as sps

    K = np.atleast_2d(np.asarray(sensitivity, dtype=float))
    noise = np.asarray(noise, dtype=float)
    N = K.shape[1]
    # No detrend per segment: removing each segment's mean empties the DC bin and, through the Hann
    # window's main lobe, lowers the next (the variance of a chirp's lowest frequencies came out
    # halved). The record's mean is removed once; below the first bin its value is held (the
    # one-sided DC bin is not doubled, so it is not used).
    noise = noise - noise.mean()
    f_welch, S_one_sided = sps.welch(noise, fs=1.0, nperseg=min(noise.size, WELCH_SEGMENT), detrend=False)
    S = np.interp(np.abs(np.fft.fftfreq(N)), f_welch[1:], S_one_sided[1:]) / 2
    K_hat = np.fft.fft(K, axis=1)
    return np.real((K_hat * S) @ np.conj(K_hat).T) / N


def coefficient_intervals(fit: TransferFunctionFit, frf: FrequencyResponse, residual, dt_s,
                          max_interval_percent=40.0) -> TransferFunctionFit:
    """The fit with standard errors from the record's own noise, and its flags from them.

    The residual (measured output minus the fit's, in the time domain) is taken as
    stationary noise; its spectrum is propagated to the frequency response through
    the estimate's output kernel and to the coefficients through the fit's
    Gauss-Newton linearisation at its optimum: ``dp = -pinv(J_r) dr`` with ``dr`` the
    change of the weighted dB/degree residuals.

    Parameters
    ----------
    fit : TransferFunctionFit
        From :func:`fit_transfer_function` on ``frf``.
    frf : FrequencyResponse
        Estimated with ``output_kernel=True``.
    residual : ndarray
        Output minus the fit's output at the record's sampling (e.g.
        ``check.y - check.y_hat`` of :func:`time_domain_check`).
    dt_s : float
        The record's sample interval, s.
    max_interval_percent : float
        A coefficient whose 95 % interval's half-width exceeds this % of its value
        is flagged as not determined (as is one on the search box's edge).

    Returns
    -------
    TransferFunctionFit
        A copy with ``standard_error`` and ``insensitive`` set.
    """
    from dataclasses import replace

    from hydrosize.identify.frf import decimated

    if frf.output_kernel is None:
        raise ValueError("the frequency response was estimated without its output kernel (output_kernel=True)")
    if fit.jacobian is None or fit.n_points == 0 or not np.all(np.isfinite(residual)):
        return replace(fit, insensitive=np.ones(len(fit.names), bool))
    _, noise = decimated(dt_s, np.asarray(residual, dtype=float), frf.omega_rad_s.max())
    idx = fit.point_index
    H = frf.H[idx]
    relative = frf.output_kernel[idx] / H[:, None]  # dH/H per output sample
    n_points = idx.size
    # The weighted residuals' sensitivity to dH/H: dB from its real part, degrees from its imaginary part.
    scale = np.sqrt(20.0 / n_points * coherence_weight(frf.coherence[idx]))
    dr = np.vstack([(scale * 20 / np.log(10))[:, None] * relative.real,
                    (scale * np.sqrt(PHASE_WEIGHT) * np.degrees(1.0))[:, None] * relative.imag])
    sensitivity = -np.linalg.pinv(fit.jacobian) @ dr
    covariance = noise_covariance(sensitivity, noise)
    standard_error = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    half = INTERVAL_Z * standard_error
    insensitive = fit.on_edge | ~np.isfinite(standard_error) | \
        (half > max_interval_percent / 100 * np.abs(fit.values))
    return replace(fit, standard_error=standard_error, insensitive=insensitive)


def refit(fit: TransferFunctionFit, frf: FrequencyResponse, model_frf: FrequencyResponse) -> TransferFunctionFit:
    """``fit`` refitted to ``model_frf`` (the same estimate of another output) from its own
    values: the same grid points and coherence weights as ``fit`` had on ``frf``, the same
    signs (denominator non-negative; the numerator's signs held where they agree), one
    trust-region run. Only ``values``, ``on_edge`` and ``cost`` mean anything.

    Parameters
    ----------
    fit : TransferFunctionFit
        A fit on ``frf`` (from :func:`fit_transfer_function`, with its ``point_index``): the
        start, the orders and the points.
    frf : FrequencyResponse
        The estimate ``fit`` was fitted to; its grid and coherence give the points and weights.
    model_frf : FrequencyResponse
        The same estimate of another output (the fit's noise-free response), on the same grid;
        its ``H`` is fitted.
    """
    from dataclasses import replace

    from scipy.optimize import least_squares

    m, n = fit.num.size - 1, fit.den.size - 1
    idx = fit.point_index
    omega, H, weight = frf.omega_rad_s[idx], model_frf.H[idx], coherence_weight(frf.coherence[idx])
    p0 = fit.values.copy()
    limit = BOX_DECADES_FACTOR * np.maximum(np.abs(p0), 1e-6 * np.max(np.abs(p0)))
    lower, upper = -limit, limit.copy()
    lower[m + 1:m + 1 + n] = 0.0
    numerator = p0[:m + 1]
    if np.all(numerator >= 0):
        lower[:m + 1] = 0.0
    elif np.all(numerator <= 0):
        upper[:m + 1] = 0.0
    if p0.size > m + 1 + n:  # the delay
        lower[-1], upper[-1] = 0.0, max(upper[-1], 2 * p0[-1])
    start = np.clip(p0, lower + 1e-9 * (upper - lower), upper - 1e-9 * (upper - lower))
    result = least_squares(_residuals, start, args=(m, n, omega, H, weight), bounds=(lower, upper), method="trf",
                           x_scale="jac", xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000)
    on_edge = _on_box_edge(result.x, lower, upper)
    on_edge[m + 1 + n:] = False
    return replace(fit, values=result.x, on_edge=on_edge, cost=float(result.fun @ result.fun))


def debiased(fit: TransferFunctionFit, refit: TransferFunctionFit, frf: FrequencyResponse,
             max_interval_percent=40.0) -> tuple:
    """``fit`` with the estimation chain's own bias taken off, or folded into its intervals.

    ``refit`` is the same estimate and fit (:func:`refit`) applied to ``fit``'s
    noise-free response under the same input: what the chain returns for a plant
    whose coefficients are known. Its departure ``b = p' - p`` is the chain's bias at that plant (windows
    that see a chirp's changing frequency, the composite's leakage: 0.3-0.6 deg of
    phase lead in the band, +0.8 % in ``b1`` on a well-determined plant).

    - Where every coefficient is determined (``fit``'s intervals computed, none
      flagged) and every shift lies within its 95 % interval or 20 % of its value,
      ``2 p - p'`` removes the bias to first order (the bootstrap's correction).
    - Otherwise the values stay and the shift becomes part of the uncertainty:
      ``standard_error = sqrt(se^2 + b^2)``, and the flags follow it. Where a
      coefficient is poorly determined the shift is itself noisy (a correction
      doubled the spread of ``b1`` on Table 6.1's low corner), and where the chain
      moves a known plant by 30-80 % (a pole far below and a pole-zero pair above
      the band) its coefficients are not determined, whatever the noise says.

    Parameters
    ----------
    fit : TransferFunctionFit
        The fit with its intervals (:func:`coefficient_intervals`); returned unchanged when it
        has none.
    refit : TransferFunctionFit
        :func:`refit` of ``fit`` to the estimate of its own noise-free response.
    frf : FrequencyResponse
        The estimate ``fit`` was fitted to (for the corrected values' cost).
    max_interval_percent : float
        A coefficient whose widened 95 % interval's half-width exceeds this % of its value
        is flagged as not determined.

    Returns
    -------
    fit : TransferFunctionFit
        ``cost`` recomputed for corrected values; the caller checks it in the
        time domain again.
    corrected : bool
        The values were corrected (not only the intervals widened).
    """
    from dataclasses import replace

    bias = refit.values - fit.values
    if fit.jacobian is None or not np.all(np.isfinite(fit.standard_error)):
        return fit, False
    if not np.all(np.isfinite(bias)):
        return replace(fit, insensitive=np.ones(len(fit.names), bool)), False
    allowed = np.maximum(0.2 * np.abs(fit.values), INTERVAL_Z * fit.standard_error)
    if fit.insensitive.any() or refit.on_edge.any() or np.any(np.abs(bias) > allowed):
        standard_error = np.hypot(fit.standard_error, bias)
        insensitive = fit.on_edge | (INTERVAL_Z * standard_error > max_interval_percent / 100 * np.abs(fit.values))
        return replace(fit, standard_error=standard_error, insensitive=insensitive,
                       message=fit.message + "; the chain's bias at the fit is part of the intervals"), False
    p = fit.values - bias
    num, den, delay = _split(p, fit.num.size - 1, fit.den.size - 1)
    idx = fit.point_index
    residual = _residuals(p, fit.num.size - 1, fit.den.size - 1, frf.omega_rad_s[idx], frf.H[idx],
                          coherence_weight(frf.coherence[idx]))
    return replace(fit, num=num, den=den, delay_s=float(delay), values=p, cost=float(residual @ residual),
                   message=fit.message + "; the chain's bias at the fit is taken off"), True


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


def identify_response(t_s, u, y, omega_rad_s, *, window_lengths_s=None, overlap=0.8, detrend="linear",
                      numerator_order=1, denominator_order=2, band_rad_s=(0.37, 7.5), coherence_min=0.6,
                      fit_delay=False, max_delay_s=0.5, minimum_phase=True, max_interval_percent=40.0,
                      source="record"):
    """The whole chain on one record: frequency response, fit, its bias taken off,
    intervals from the record's noise, and the time-domain check.

    Parameters
    ----------
    t_s, u, y : ndarray
        The record: uniform time (s), input (V), output (m/s).
    omega_rad_s : ndarray
        Frequency grid of the estimate, rad/s.
    window_lengths_s, overlap, detrend
        The estimate's settings (:func:`hydrosize.identify.frf.estimate_frf`).
    numerator_order, denominator_order, band_rad_s, coherence_min, fit_delay, max_delay_s, minimum_phase
        The fit's settings (:func:`fit_transfer_function`).
    max_interval_percent : float
        The flag's threshold (:func:`coefficient_intervals`).
    source : str
        Name used in error messages.

    Returns
    -------
    frf : FrequencyResponse
        Without its output kernel (it is large and used only here).
    fit : TransferFunctionFit
    check : TimeDomainCheck
    """
    from dataclasses import replace

    from hydrosize.identify.frf import estimate_frf

    def estimate(output, output_kernel=False):
        return estimate_frf(t_s, u, output, omega_rad_s, window_lengths_s, overlap, detrend, source=source,
                            output_kernel=output_kernel)

    frf = estimate(y, output_kernel=True)
    fit = fit_transfer_function(frf, numerator_order, denominator_order, band_rad_s, coherence_min, fit_delay,
                                max_delay_s, minimum_phase)
    check = time_domain_check(fit, t_s, u, y)
    dt_s = float(np.median(np.diff(t_s)))
    if fit.n_points and np.all(np.isfinite(check.y_hat)):
        fit = coefficient_intervals(fit, frf, check.y - check.y_hat, dt_s, max_interval_percent)
        # The chain's own bias at the fitted plant: identify the fit's noise-free response.
        fit, corrected = debiased(fit, refit(fit, frf, estimate(check.y_hat)), frf, max_interval_percent)
        if corrected:  # new values: their residual and intervals
            check = time_domain_check(fit, t_s, u, y)
            fit = coefficient_intervals(fit, frf, check.y - check.y_hat, dt_s, max_interval_percent)
    else:
        fit = replace(fit, insensitive=np.ones(len(fit.names), bool))
    frf.output_kernel = None
    return frf, fit, check
