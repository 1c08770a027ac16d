"""Command signals, sampled on a uniform grid (volts against seconds).

Every signal is ``offset + amplitude * shape(t)``, then, if asked, a
dead-band compensation ``sign(u) * width`` is added to each non-zero
sample, as the rig's controller did for the pump's 1.82 V dead zone.
"""
from pathlib import Path

import numpy as np

from hydrosize.errors import SpecError
from hydrosize.sim.filters import butterworth_sos, sosfilt

__all__ = ["CHIRP_NOISE_RATE_HZ", "chirp", "chirp_envelope", "chirp_frequency_rad_s", "chirp_noise",
           "chirp_phase_rad", "duration_s", "multistep_shape", "read_command_csv", "sample", "smoothstep5"]

# Chirp noise is drawn at a fixed rate, independent of the solver step, so
# halving the step does not change the excitation.
CHIRP_NOISE_RATE_HZ = 200.0


def duration_s(spec, base_dir=None) -> float:
    """Record length of a signal spec, s.

    Parameters
    ----------
    spec : signal spec
        One of the ``signal`` section's kinds (step, square, multistep, chirp,
        csv); a CSV command lasts until its last ``t``.
    base_dir : path-like, optional
        Folder a relative CSV path is taken from (default: the current directory).
    """
    if spec.kind == "csv":
        t, _ = read_command_csv(spec.path, base_dir)
        return float(t[-1])
    return float(spec.duration_s)


def sample(spec, t_s: np.ndarray, base_dir=None) -> np.ndarray:
    """Command in volts at the times ``t_s`` (s) for a signal spec.

    Parameters
    ----------
    spec : signal spec
        One of the ``signal`` section's kinds (step, square, multistep, chirp, csv).
    t_s : array_like
        Sample times, s.
    base_dir : path-like, optional
        Folder a relative CSV path is taken from (default: the current directory).
    """
    t_s = np.asarray(t_s, dtype=float)
    kind = spec.kind
    if kind == "step":
        shape = (t_s >= spec.start_s).astype(float)
    elif kind == "square":
        phase = np.floor((t_s - spec.start_s) / (0.5 * spec.period_s))
        shape = np.where(t_s >= spec.start_s, np.where(phase % 2 == 0, 1.0, -1.0), 0.0)
    elif kind == "multistep":
        shape = multistep_shape(t_s, spec.levels, spec.hold_s, spec.ramp_s)
    elif kind == "chirp":
        return _finish(spec, chirp(t_s, spec))
    elif kind == "csv":
        t_file, u_file = read_command_csv(spec.path, base_dir)
        shape = np.interp(t_s, t_file, u_file)
    else:  # pragma: no cover - the spec's discriminator rules this out
        raise ValueError(f"unknown signal kind {kind!r}")
    return _finish(spec, spec.amplitude_v * shape)


def _finish(spec, shaped: np.ndarray) -> np.ndarray:
    u = spec.offset_v + shaped
    if spec.dead_band_compensation_v > 0:
        u = u + np.sign(u) * spec.dead_band_compensation_v
    return u


def smoothstep5(tau):
    """Quintic ramp ``10 tau^3 - 15 tau^4 + 6 tau^5`` on [0, 1], clipped outside.

    Parameters
    ----------
    tau : float or ndarray
        Normalised time through the ramp (0 at its start, 1 at its end).
    """
    tau = np.clip(tau, 0.0, 1.0)
    return tau ** 3 * (10.0 - 15.0 * tau + 6.0 * tau ** 2)


def multistep_shape(t_s, levels, hold_s, ramp_s):
    """Normalised multistep polynomial: hold each level, quintic ramp to the next.

    Parameters
    ----------
    t_s : ndarray
        Sample times, s, from the start of the first hold; after the last
        level's hold the shape stays at the last level.
    levels : sequence of float
        Normalised levels (-1..1), visited in order.
    hold_s : float
        Hold time at each level, s.
    ramp_s : float
        Ramp time from one level to the next, s.
    """
    levels = np.asarray(levels, dtype=float)
    period = hold_s + ramp_s
    k = np.clip(np.floor(t_s / period).astype(int), 0, len(levels) - 1)
    k_next = np.minimum(k + 1, len(levels) - 1)
    tau = (t_s - k * period - hold_s) / ramp_s
    return levels[k] + (levels[k_next] - levels[k]) * smoothstep5(tau)


def chirp_frequency_rad_s(t_s, spec):
    """Instantaneous frequency of eq. 6.10, rad/s.

    Parameters
    ----------
    t_s : float or ndarray
        Time from the chirp's start, s.
    spec : ChirpSignal
        The chirp: ``omega_min_rad_s``, ``omega_max_rad_s``, ``duration_s`` (T) and ``h1``.
    """
    h2 = 1.0 / np.expm1(spec.h1)
    return spec.omega_min_rad_s + h2 * np.expm1(spec.h1 * t_s / spec.duration_s) * (
        spec.omega_max_rad_s - spec.omega_min_rad_s)


def chirp_phase_rad(t_s, spec):
    """Phase, the integral of eq. 6.10 from 0 (eq. 6.11), rad.

    Parameters
    ----------
    t_s : float or ndarray
        Time from the chirp's start, s.
    spec : ChirpSignal
        The chirp: ``omega_min_rad_s``, ``omega_max_rad_s``, ``duration_s`` (T) and ``h1``.
    """
    h2 = 1.0 / np.expm1(spec.h1)
    span = spec.omega_max_rad_s - spec.omega_min_rad_s
    big_t = spec.duration_s
    return spec.omega_min_rad_s * t_s + h2 * span * (big_t / spec.h1 * np.expm1(spec.h1 * t_s / big_t) - t_s)


def chirp_envelope(t_s, spec):
    """Raised-cosine fade-in and fade-out over the given fractions of T.

    Parameters
    ----------
    t_s : ndarray
        Time from the chirp's start, s; the envelope is 0 outside ``[0, T]``.
    spec : ChirpSignal
        The chirp: ``duration_s`` (T), ``fade_in_fraction`` and ``fade_out_fraction``.
    """
    big_t = spec.duration_s
    env = np.ones_like(t_s)
    t_in = spec.fade_in_fraction * big_t
    t_out = spec.fade_out_fraction * big_t
    if t_in > 0:
        rising = t_s < t_in
        env[rising] = 0.5 * (1 - np.cos(np.pi * t_s[rising] / t_in))
    if t_out > 0:
        falling = t_s > big_t - t_out
        env[falling] = 0.5 * (1 - np.cos(np.pi * np.clip(big_t - t_s[falling], 0, None) / t_out))
    env[(t_s < 0) | (t_s > big_t)] = 0.0
    return env


def chirp(t_s, spec):
    """The thesis chirp in volts, before offset and dead-band compensation.

    ``(A sin(theta(t)) + n(t)) * envelope(t)`` with positive half-waves
    scaled by ``amplitude_v`` and negative ones by ``negative_amplitude_v``;
    ``n`` is seeded white noise low-passed at ``omega_max`` (2nd-order
    Butterworth) and scaled to ``noise_fraction * amplitude_v`` RMS.

    Parameters
    ----------
    t_s : ndarray
        Time from the chirp's start, s.
    spec : ChirpSignal
        The chirp: frequencies, length, amplitudes, fades and noise.
    """
    wave = np.sin(chirp_phase_rad(t_s, spec))
    negative = spec.amplitude_v if spec.negative_amplitude_v is None else spec.negative_amplitude_v
    shaped = np.where(wave >= 0, spec.amplitude_v * wave, negative * wave)
    if spec.noise_fraction > 0:
        shaped = shaped + spec.noise_fraction * abs(spec.amplitude_v) * chirp_noise(t_s, spec)
    return shaped * chirp_envelope(t_s, spec)


def chirp_noise(t_s, spec):
    """Unit-RMS low-passed noise of a chirp spec, interpolated to ``t_s``.

    Parameters
    ----------
    t_s : float or ndarray
        Time from the chirp's start, s; the noise holds its end values outside ``[0, T]``.
    spec : ChirpSignal
        The chirp: ``duration_s``, ``omega_max_rad_s`` (the low-pass) and ``noise_seed``.
    """
    n = int(np.ceil(spec.duration_s * CHIRP_NOISE_RATE_HZ)) + 1
    rng = np.random.default_rng(spec.noise_seed)
    white = rng.standard_normal(n)
    cutoff_hz = spec.omega_max_rad_s / (2 * np.pi)
    sos = butterworth_sos(2, cutoff_hz, CHIRP_NOISE_RATE_HZ)
    coloured = sosfilt(sos, white, np.zeros((sos.shape[0], 2)))
    coloured /= np.sqrt(np.mean(coloured ** 2))
    grid = np.arange(n) / CHIRP_NOISE_RATE_HZ
    return np.interp(t_s, grid, coloured)


def read_command_csv(path, base_dir=None):
    """Read a ``t,u`` CSV (s, V); raise :class:`SpecError` naming the file if it is unusable.

    Parameters
    ----------
    path : path-like
        The CSV file: header ``t,u``, at least two rows, ``t`` from 0 s or
        later and strictly increasing.
    base_dir : path-like, optional
        Folder a relative ``path`` is taken from (default: the current directory).
    """
    path = Path(path)
    if not path.is_absolute() and base_dir is not None:
        path = Path(base_dir) / path
    if not path.is_file():
        raise SpecError(f"signal.path: CSV file {path} not found")
    try:
        with open(path, encoding="utf-8") as handle:
            header = [h.strip() for h in handle.readline().split(",")]
            if header[:2] != ["t", "u"]:
                raise SpecError(f"{path}: the first line must be the header 't,u' (got {','.join(header)!r})")
            data = np.loadtxt(handle, delimiter=",", ndmin=2)
    except ValueError as exc:
        raise SpecError(f"{path}: not a numeric t,u table ({exc})") from None
    if data.shape[0] < 2 or data.shape[1] != 2:
        raise SpecError(f"{path}: need at least two rows of two columns t,u")
    t, u = data[:, 0], data[:, 1]
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
        raise SpecError(f"{path}: t and u must be finite numbers")
    if np.any(np.diff(t) <= 0):
        row = int(np.argmax(np.diff(t) <= 0)) + 3
        raise SpecError(f"{path}: t must increase strictly (line {row})")
    if t[0] < 0:
        raise SpecError(f"{path}: t must start at or after 0 s")
    return t, u
