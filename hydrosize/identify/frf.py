"""Frequency response from an input/output record: composite-window H1 with coherence.

For each window length ``T_w`` the record is cut into overlapped windows,
each detrended and Hann-tapered, and the auto- and cross-spectra are
evaluated by a direct DFT at the points of a log frequency grid (the
chirp-z idea: only the frequencies asked for, not the FFT's linear bins).
Averaging over the windows gives ``G_uu``, ``G_yy``, ``G_uy`` per window
length; at each frequency the window lengths long enough to hold two
periods are combined, each weighted by the inverse square of its random
error (CIFER's composite, Tischler & Remple 2012, ch. 7), and

    H1 = G_uy / G_uu,      gamma^2 = |G_uy|^2 / (G_uu G_yy),
    eps_r = sqrt(1 - gamma^2) / (|gamma| sqrt(2 n_d))   (Bendat & Piersol)

with ``n_d`` the effective number of averages (overlap counted). The whole
record, untapered, joins the composite as one more window (see
:func:`estimate_frf`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from hydrosize.errors import UserError

__all__ = ["MIN_PERIODS_PER_WINDOW", "OVERSAMPLING", "decimated", "default_window_lengths_s", "estimate_frf",
           "FrequencyResponse", "log_grid", "random_error", "uniform_record", "window_spectra"]

# An averaged window estimates a frequency only if it holds this many periods
# of it: with fewer, the sweep's spectrum changes across the Hann main lobe
# and H1 is biased (0.5 dB, 10 deg at two periods on a 1 rad/s plant).
MIN_PERIODS_PER_WINDOW = 6.0
# Decimate so that the highest grid frequency sits this far below Nyquist.
OVERSAMPLING = 10.0


@dataclass
class FrequencyResponse:
    """An estimated frequency response on a frequency grid.

    Attributes
    ----------
    omega_rad_s : ndarray
        Grid, rad/s.
    H : ndarray of complex
        H1 estimate, output units per input unit (m/s per V).
    coherence : ndarray
        gamma^2, 0-1.
    random_error : ndarray
        Normalised random error of |H| (eps_r), -.
    G_uu, G_yy, G_uy : ndarray
        Composite one-sided spectra (input, output, cross), units^2/(rad/s).
    n_averages : ndarray
        Effective number of independent averages behind each point.
    window_lengths_s : ndarray
        Window lengths that were combined, s.
    output_kernel : ndarray of complex or None
        Shape (n_omega, N): the first-order change of ``H`` per sample of the decimated output
        (``dH = output_kernel @ dy``, see :meth:`output_change`); None unless the estimate was
        asked for it (``output_kernel=True``). Not stored in the artefact.
    kernel_dt_s : float
        Sample interval of the decimated output the kernel applies to, s (NaN without one).
    """

    omega_rad_s: np.ndarray
    H: np.ndarray
    coherence: np.ndarray
    random_error: np.ndarray
    G_uu: np.ndarray
    G_yy: np.ndarray
    G_uy: np.ndarray
    n_averages: np.ndarray
    window_lengths_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    output_kernel: Optional[np.ndarray] = field(default=None, repr=False)
    kernel_dt_s: float = float("nan")

    def output_change(self, dy) -> np.ndarray:
        """First-order change of ``H`` when the (decimated, ``kernel_dt_s``-sampled) output
        changes by ``dy``: ``H`` is linear in the output once the composite's weights are
        held, ``dH = output_kernel @ dy``. None when the estimate kept no kernel.

        Parameters
        ----------
        dy : array_like, shape (N,)
            Change of the decimated output, one value per ``kernel_dt_s`` sample, output units (m/s).
        """
        return None if self.output_kernel is None else self.output_kernel @ np.asarray(dy, dtype=float)

    @property
    def magnitude_db(self) -> np.ndarray:
        """20 log10 |H|, dB."""
        return 20 * np.log10(np.abs(self.H))

    @property
    def phase_deg(self) -> np.ndarray:
        """Unwrapped phase of H, deg."""
        return np.degrees(np.unwrap(np.angle(self.H)))


def log_grid(omega_min_rad_s: float, omega_max_rad_s: float, points: int) -> np.ndarray:
    """``points`` log-spaced frequencies from ``omega_min`` to ``omega_max``, rad/s.

    Parameters
    ----------
    omega_min_rad_s, omega_max_rad_s : float
        First and last frequency of the grid (both included), rad/s.
    points : int
        Number of frequencies.
    """
    return np.geomspace(omega_min_rad_s, omega_max_rad_s, int(points))


def default_window_lengths_s(record_s: float, count: int = 5) -> np.ndarray:
    """Five window lengths from half the record down to a tenth, s (CIFER's spread).

    Parameters
    ----------
    record_s : float
        Record duration, s.
    count : int
        Number of window lengths, log-spaced (default 5).
    """
    return np.geomspace(record_s / 2, record_s / 10, count)


def uniform_record(t_s, u, y, source: str = "record"):
    """Check a record is usable and return ``(dt_s, u, y)`` as float arrays.

    Parameters
    ----------
    t_s : array_like
        Sample times, s.
    u, y : array_like
        Input (pump command, V) and output (piston velocity, m/s) at those times.
    source : str
        Name used in error messages.

    Raises
    ------
    UserError
        Lengths differ, fewer than 16 samples, values not finite, time not
        strictly increasing or not uniformly sampled (1 % tolerance).
    """
    t_s, u, y = (np.asarray(a, dtype=float).ravel() for a in (t_s, u, y))
    if not (t_s.size == u.size == y.size):
        raise UserError(f"{source}: time, input and output have different lengths ({t_s.size}, {u.size}, {y.size})")
    if t_s.size < 16:
        raise UserError(f"{source}: need at least 16 samples, got {t_s.size}")
    for name, values in (("time", t_s), ("input", u), ("output", y)):
        bad = ~np.isfinite(values)
        if bad.any():
            raise UserError(f"{source}: {name} has NaN or infinite values (first at sample {int(np.argmax(bad))})")
    steps = np.diff(t_s)
    if np.any(steps <= 0):
        raise UserError(f"{source}: time is not strictly increasing (at sample {int(np.argmax(steps <= 0)) + 1})")
    dt = float(np.median(steps))
    uneven = np.abs(steps - dt) > 0.01 * dt
    if uneven.any():
        k = int(np.argmax(uneven))
        raise UserError(f"{source}: time is not uniformly sampled: the step before sample {k + 1} is "
                        f"{steps[k]:.6g} s, the record's is {dt:.6g} s (1 % allowed)")
    return dt, u, y


def decimated(dt_s, x, omega_max_rad_s):
    """``(dt_s, x)`` low-passed and decimated as :func:`estimate_frf` does for a grid up to
    ``omega_max_rad_s`` (zero phase, so nothing is delayed; the cut-off is well above the grid).

    Parameters
    ----------
    dt_s : float
        Sample interval of ``x``, s.
    x : array_like
        Uniformly sampled signal.
    omega_max_rad_s : float
        Highest frequency of the grid, rad/s; the signal is kept as it is when decimating
        by less than 2 would do.
    """
    q = int(np.pi / dt_s / (OVERSAMPLING * omega_max_rad_s))
    if q < 2:
        return dt_s, np.asarray(x, dtype=float)
    from scipy import signal as sps

    sos = sps.butter(8, 0.8 / q, output="sos")
    return dt_s * q, sps.sosfiltfilt(sos, x)[::q]


def _decimate(dt_s, u, y, omega_max_rad_s):
    """Low-pass and decimate both signals alike (the ratio H is unchanged)."""
    _, u = decimated(dt_s, u, omega_max_rad_s)
    dt_out, y = decimated(dt_s, y, omega_max_rad_s)
    return dt_out, u, y


def _effective_averages(n_windows: int, hop: int, taper: np.ndarray) -> float:
    """Welch's equivalent number of independent averages for overlapped windows."""
    if n_windows <= 1:
        return float(n_windows)
    norm = np.sum(taper ** 2)
    total = 1.0
    for k in range(1, n_windows):
        shift = k * hop
        if shift >= taper.size:
            break
        rho = np.sum(taper[:-shift] * taper[shift:]) / norm
        total += 2 * (1 - k / n_windows) * rho ** 2
    return n_windows / total


def window_spectra(dt_s, u, y, omega_rad_s, window_s, overlap=0.8, detrend="linear", taper="hann",
                   output_kernel=False):
    """Averaged spectra for one window length.

    Parameters
    ----------
    dt_s : float
        Sample interval, s.
    u, y : ndarray
        Input and output samples.
    omega_rad_s : ndarray
        Frequencies to evaluate, rad/s.
    window_s : float
        Window length, s.
    overlap : float
        Overlap of successive windows, fraction.
    detrend : {"linear", "mean"}
        What to remove from each window before the taper.
    taper : {"hann", "rectangular"}
        Window shape.
    output_kernel : bool
        Also return the kernel that maps the output to the cross-spectrum.

    Returns
    -------
    G_uu, G_yy, G_uy : ndarray
        One-sided spectral densities, units^2 s/rad.
    n_d : float
        Effective number of averages.
    kernel : ndarray, only with ``output_kernel``
        ``(n_omega, len(y))``: ``G_uy = kernel @ y`` (the cross-spectrum is linear in the output).
    """
    n = min(int(round(window_s / dt_s)), u.size)
    hop = max(1, int(round(n * (1 - overlap))))
    starts = np.arange(0, u.size - n + 1, hop)
    taper = np.hanning(n) if taper == "hann" else np.ones(n)
    tau = np.arange(n) * dt_s
    # Direct DFT at the grid frequencies: an n x n_omega kernel.
    kernel = np.exp(-1j * np.outer(tau, omega_rad_s))
    index = starts[:, None] + np.arange(n)[None, :]
    segments_u, segments_y = u[index], y[index]
    if detrend == "linear":
        basis = np.vstack([np.ones(n), tau - tau.mean()]).T
        pinv = np.linalg.pinv(basis)
        segments_u = segments_u - (segments_u @ pinv.T) @ basis.T
        segments_y = segments_y - (segments_y @ pinv.T) @ basis.T
    else:
        segments_u = segments_u - segments_u.mean(axis=1, keepdims=True)
        segments_y = segments_y - segments_y.mean(axis=1, keepdims=True)
    U = (segments_u * taper) @ kernel * dt_s
    Y = (segments_y * taper) @ kernel * dt_s
    # One-sided density in units^2 per rad/s: 2 |X|^2 / (2 pi * sum(w^2) dt).
    scale = 2.0 / (2 * np.pi * np.sum(taper ** 2) * dt_s)
    G_uu = scale * np.mean(np.abs(U) ** 2, axis=0)
    G_yy = scale * np.mean(np.abs(Y) ** 2, axis=0)
    G_uy = scale * np.mean(np.conj(U) * Y, axis=0)
    n_d = _effective_averages(starts.size, hop, taper)
    if not output_kernel:
        return G_uu, G_yy, G_uy, n_d
    # Y_k = y[window k] @ tapered, with the detrend's projection folded in.
    tapered = taper[:, None] * kernel * dt_s
    if detrend == "linear":
        tapered = tapered - pinv.T @ (basis.T @ tapered)
    else:
        tapered = tapered - tapered.mean(axis=0, keepdims=True)
    out = np.zeros((omega_rad_s.size, y.size), dtype=complex)
    weights = scale / starts.size * np.conj(U)  # (windows, n_omega)
    for k, start in enumerate(starts):
        out[:, start:start + n] += weights[k][:, None] * tapered.T
    return G_uu, G_yy, G_uy, n_d, out


def random_error(coherence, n_averages):
    """Normalised random error of |H1| (Bendat & Piersol): sqrt(1-g2)/(|g| sqrt(2 n_d)).

    Parameters
    ----------
    coherence : array_like
        Magnitude-squared coherence g2 (clipped to [1e-12, 1]).
    n_averages : array_like
        Effective number of independent averages n_d, broadcast with ``coherence``.
    """
    coherence = np.clip(np.asarray(coherence, dtype=float), 1e-12, 1.0)
    return np.sqrt(1 - coherence) / (np.sqrt(coherence) * np.sqrt(2 * np.asarray(n_averages, dtype=float)))


def estimate_frf(t_s, u, y, omega_rad_s, window_lengths_s=None, overlap=0.8, detrend="linear",
                 include_record=True, source="record", output_kernel=False) -> FrequencyResponse:
    """Composite-window H1 estimate with coherence and random error.

    Parameters
    ----------
    t_s : ndarray
        Uniformly sampled time, s.
    u : ndarray
        Input (pump command), V.
    y : ndarray
        Output (piston velocity), m/s.
    omega_rad_s : ndarray
        Frequency grid, rad/s (e.g. :func:`log_grid`).
    window_lengths_s : sequence of float, optional
        Window lengths to combine, s; default :func:`default_window_lengths_s`.
        A window needs at least two averages to give a coherence, so each is
        capped at 2/3 of the record.
    overlap : float
        Overlap of successive windows, fraction.
    detrend : {"linear", "mean"}
        Removed from each window before the taper.
    include_record : bool
        Also combine the whole record as one untapered window (unbiased
        where the record starts and ends at rest, as a faded chirp does).
    source : str
        Name used in error messages.
    output_kernel : bool
        Also keep the estimate's first-order response to a change of the
        output (:meth:`FrequencyResponse.output_change`), for coefficient
        intervals from the record's own noise.

    Returns
    -------
    FrequencyResponse
    """
    dt_s, u, y = uniform_record(t_s, u, y, source)
    omega_rad_s = np.asarray(omega_rad_s, dtype=float)
    record_s = dt_s * (u.size - 1)
    dt_s, u, y = _decimate(dt_s, u, y, omega_rad_s.max())
    lengths = np.asarray(default_window_lengths_s(record_s) if window_lengths_s is None
                         else window_lengths_s, dtype=float)
    lengths = np.unique(np.minimum(lengths, record_s * 2 / 3))[::-1]
    shape = (lengths.size, omega_rad_s.size)
    G = {key: np.zeros(shape, dtype=complex if key == "uy" else float) for key in ("uu", "yy", "uy")}
    n_d = np.zeros(lengths.size)
    kernels = []
    for i, length in enumerate(lengths):
        G["uu"][i], G["yy"][i], G["uy"][i], n_d[i], *kernel = window_spectra(
            dt_s, u, y, omega_rad_s, length, overlap, detrend, output_kernel=output_kernel)
        kernels += kernel
    tiny = np.finfo(float).tiny
    gamma2 = np.abs(G["uy"]) ** 2 / np.maximum(G["uu"] * G["yy"], tiny)
    eps = random_error(gamma2, n_d[:, None])
    # Use an averaged window only where it holds enough periods (its leakage
    # bias, from the sweep's fast-changing spectrum, is then ~0.1 dB).
    usable = lengths[:, None] * omega_rad_s[None, :] >= MIN_PERIODS_PER_WINDOW * 2 * np.pi
    # The coherence needs averages: where no window qualifies, take the longest's.
    for_coherence = usable.copy()
    for_coherence[0] |= ~usable.any(axis=0)
    inverse_variance = np.where(for_coherence, 1.0 / np.maximum(eps, 1e-6) ** 2, 0.0)
    weight = inverse_variance / inverse_variance.sum(axis=0, keepdims=True)
    G_uu = np.sum(weight * G["uu"], axis=0)
    G_yy = np.sum(weight * G["yy"], axis=0)
    G_uy = np.sum(weight * G["uy"], axis=0)
    coherence = np.clip(np.abs(G_uy) ** 2 / np.maximum(G_uu * G_yy, tiny), 0.0, 1.0)
    n_combined = np.sum(np.where(usable, n_d[:, None], 0.0), axis=0)
    if include_record:
        # The whole record as one more window, untapered: the chirp's own fades
        # taper it, so it has no leakage bias and the finest resolution, but a
        # single average and no coherence of its own. Its random error is the
        # one a single average has at the coherence the windows measured.
        R_uu, R_yy, R_uy, _, *kernel = window_spectra(dt_s, u, y, omega_rad_s, dt_s * u.size, 0.0, detrend,
                                                      taper="rectangular", output_kernel=output_kernel)
        kernels += kernel
        eps_record = random_error(coherence, 1.0)
        inverse_variance = np.vstack([np.where(usable, inverse_variance, 0.0),
                                      1.0 / np.maximum(eps_record, 1e-6) ** 2])
        weight = inverse_variance / inverse_variance.sum(axis=0, keepdims=True)
        G_uu = np.sum(weight * np.vstack([G["uu"], R_uu]), axis=0)
        G_yy = np.sum(weight * np.vstack([G["yy"], R_yy]), axis=0)
        G_uy = np.sum(weight * np.vstack([G["uy"], R_uy]), axis=0)
        n_combined = n_combined + 1
        lengths = np.append(lengths, dt_s * u.size)
    # Inverse-variance combination; the windows share data, so this is optimistic.
    error = 1.0 / np.sqrt(inverse_variance.sum(axis=0))
    combined = None
    if output_kernel:
        # H = sum_i w_i G_uy,i / G_uu with the weights held: linear in the output.
        combined = sum(weight[i][:, None] * k for i, k in enumerate(kernels)) / np.maximum(G_uu, tiny)[:, None]
    return FrequencyResponse(omega_rad_s=omega_rad_s, H=G_uy / np.maximum(G_uu, tiny), coherence=coherence,
                             random_error=error, G_uu=G_uu, G_yy=G_yy, G_uy=G_uy, n_averages=n_combined,
                             window_lengths_s=lengths, output_kernel=combined, kernel_dt_s=dt_s)
