"""Digital Butterworth filters as second-order sections, and zero-phase filtering.

The same designs and the same arithmetic as ``scipy.signal.butter(..., output='sos')``,
``sosfilt`` and ``sosfiltfilt`` (odd extension, steady-state initial conditions), kept
here because importing ``scipy.signal`` costs 0.7-0.9 s of start-up (its docstring
machinery), ten times the run of a shipped case; ``tests/test_filters.py`` holds them
to scipy's.

>>> import numpy as np
>>> sos = butterworth_sos(2, 10.0, 100.0)
>>> sos.shape
(1, 6)
>>> y = sosfiltfilt(sos, np.ones(50))
>>> bool(np.allclose(y, 1.0))
True
"""
from __future__ import annotations

import functools
import math

import numpy as np

__all__ = ["butterworth_sos", "sosfilt", "sosfilt_python", "sosfilt_zi", "sosfiltfilt"]


def butterworth_sos(order: int, cutoff_hz: float, sample_rate_hz: float, kind: str = "low") -> np.ndarray:
    """A digital Butterworth filter as second-order sections (``b0 b1 b2 1 a1 a2`` rows).

    Parameters
    ----------
    order : int
        The filter's order, at least 1.
    cutoff_hz : float
        The -3 dB frequency, below the Nyquist frequency.
    sample_rate_hz : float
        The rate of the samples filtered.
    kind : {'low', 'high'}
        Low-pass or high-pass.

    Returns
    -------
    ndarray, shape (ceil(order / 2), 6)
        The sections, the whole gain in the first, the poles nearest the unit circle last
        (scipy's ``zpk2sos`` order).

    Raises
    ------
    ValueError
        An order below 1, a cutoff not inside (0, Nyquist), or another ``kind``.
    """
    # A copy of a design made once per setting (designing took 1 ms of a 19 ms optimiser evaluation).
    return _design(int(order), float(cutoff_hz), float(sample_rate_hz), kind).copy()


@functools.lru_cache(maxsize=32)
def _design(order, cutoff_hz, sample_rate_hz, kind):
    nyquist_fraction = 2.0 * float(cutoff_hz) / float(sample_rate_hz)
    if order < 1 or not 0.0 < nyquist_fraction < 1.0 or kind not in ("low", "high"):
        raise ValueError(f"a Butterworth filter needs order >= 1, 0 < cutoff < Nyquist and kind low or high "
                         f"(got order {order}, cutoff {cutoff_hz:g} Hz at {sample_rate_hz:g} Hz, kind {kind!r})")
    # The analogue prototype, pre-warped, then the bilinear map at fs = 2 (scipy's steps).
    prototype = -np.exp(1j * np.pi * np.arange(-order + 1, order, 2) / (2 * order))
    warped = 4.0 * math.tan(math.pi * nyquist_fraction / 2.0)
    if kind == "low":
        poles, zeros, gain = warped * prototype, np.zeros(0), warped ** order
        digital_zeros = -np.ones(order)
    else:
        poles, zeros, gain = warped / prototype, np.zeros(order), float(np.real(1.0 / np.prod(-prototype)))
        digital_zeros = (4.0 + zeros) / (4.0 - zeros)
    digital_poles = (4.0 + poles) / (4.0 - poles)
    gain = gain * float(np.real(np.prod(4.0 - zeros) / np.prod(4.0 - poles)))
    # scipy's zpk2sos pairing: the pole nearest the unit circle first, with the zero nearest it
    # and then the nearest left; an odd order's real pole pairs with a pole and a zero at the
    # origin. The sections run in the opposite order: the nearest the unit circle last.
    upper = [complex(pole) for pole in digital_poles if pole.imag > 1e-12 * abs(pole)]
    if order % 2:
        upper.append(complex(float(digital_poles[np.argmin(np.abs(digital_poles.imag))].real), 0.0))
    upper.sort(key=abs, reverse=True)
    zeros_left = [complex(float(digital_zeros[0].real), 0.0)] * order + ([0j] if order % 2 else [])
    rows = []
    for pole in upper:
        chosen = []
        for _ in range(2):
            if zeros_left:
                chosen.append(zeros_left.pop(int(np.argmin([abs(z - pole) for z in zeros_left]))))
        b = np.real(np.poly(chosen)) if chosen else np.ones(1)
        a = np.real(np.poly([pole, pole.conjugate()] if pole.imag else [pole, 0.0]))
        rows.append(np.concatenate((np.pad(b, (0, 3 - b.size)), a)))
    sos = np.array(rows[::-1])
    sos[0, :3] *= gain
    return sos


def sosfilt(sos, x, zi):
    """``x`` through the sections ``sos`` from the states ``zi`` (transposed direct form II,
    scipy's ``sosfilt``): the output, and ``zi`` updated in place to the final states.

    Parameters
    ----------
    sos : ndarray, shape (sections, 6)
        Normalised sections (``a0 = 1``), C-contiguous floats.
    x : ndarray
        The samples, 1-D floats.
    zi : ndarray, shape (sections, 2)
        The initial states; changed in place.

    Returns
    -------
    ndarray
        The filtered samples.
    """
    return _jitted_sosfilt()(sos, x, zi)


@functools.lru_cache(maxsize=None)
def _jitted_sosfilt():
    # Jitted on first use (and cached on disk): importing this module loads no numba.
    from numba import njit

    return njit(cache=True)(sosfilt_python)


def sosfilt_python(sos, x, zi):
    """:func:`sosfilt` in plain Python (the jitted path's source, for tests and debugging).

    Parameters
    ----------
    sos : ndarray, shape (sections, 6)
        Normalised sections (``a0 = 1``).
    x : ndarray
        The samples, 1-D floats.
    zi : ndarray, shape (sections, 2)
        The initial states; changed in place to the final states.
    """
    y = np.empty_like(x)
    n_sections = sos.shape[0]
    for n in range(x.shape[0]):
        current = x[n]
        for s in range(n_sections):
            new = sos[s, 0] * current + zi[s, 0]
            zi[s, 0] = sos[s, 1] * current - sos[s, 4] * new + zi[s, 1]
            zi[s, 1] = sos[s, 2] * current - sos[s, 5] * new
            current = new
        y[n] = current
    return y


def sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """The states of ``sos`` at rest under a unit input (scipy's ``sosfilt_zi``), shape (sections, 2).

    Parameters
    ----------
    sos : array_like, shape (sections, 6)
        The sections, ``b0 b1 b2 a0 a1 a2`` rows (each is divided by its ``a0``).
    """
    zi = np.empty((sos.shape[0], 2))
    scale = 1.0
    for s, section in enumerate(np.asarray(sos, dtype=float)):
        b, a = section[:3] / section[3], section[3:] / section[3]
        i_minus_a = np.array([[1.0 + a[1], -1.0], [a[2], 1.0]])  # I - companion(a).T
        zi[s] = scale * np.linalg.solve(i_minus_a, b[1:] - a[1:] * b[0])
        scale *= b.sum() / a.sum()
    return zi


def sosfiltfilt(sos: np.ndarray, x) -> np.ndarray:
    """``x`` filtered forwards and backwards by ``sos``: zero phase, the magnitude squared.

    The ends are extended by odd reflection over ``3 (2 sections + 1)`` samples (less one per
    first-order section) and each pass starts in the steady state of its first sample, as
    scipy's ``sosfiltfilt`` does by default.

    Parameters
    ----------
    sos : array_like, shape (sections, 6)
        Normalised sections (``a0 = 1``), as :func:`butterworth_sos` gives them.
    x : array_like
        The samples, 1-D.

    Raises
    ------
    ValueError
        ``x`` not longer than the extension.
    """
    sos = np.ascontiguousarray(sos, dtype=float)
    x = np.asarray(x, dtype=float)
    taps = 2 * sos.shape[0] + 1 - min(int(np.sum(sos[:, 2] == 0)), int(np.sum(sos[:, 5] == 0)))
    edge = 3 * taps
    if x.size <= edge:
        raise ValueError(f"zero-phase filtering needs more than {edge} samples (got {x.size})")
    extended = np.concatenate((2 * x[0] - x[edge:0:-1], x, 2 * x[-1] - x[-2:-(edge + 2):-1]))
    zi = sosfilt_zi(sos)
    y = sosfilt(sos, extended, zi * extended[0])
    y = sosfilt(sos, np.ascontiguousarray(y[::-1]), zi * y[-1])[::-1]
    return y[edge:-edge]
