"""Figures of an identification (chapter 6): per-case Bode plots with
coherence (figures 6.3-6.4), every case together (6.9), the time-domain
check (6.10), and the family's Bode plots and step responses (6.12-6.13)."""
from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["FAMILY_OMEGA_RAD_S", "FAMILY_STEP_T_S", "all_cases_figure", "bode_axes", "bode_figure",
           "family_figure", "time_check_figure"]

# The family figure's frequency grid (rad/s) and unit-step time (s).
FAMILY_OMEGA_RAD_S = np.geomspace(0.1, 100, 400)
FAMILY_STEP_T_S = np.linspace(0, 5, 500)


def bode_axes(title: str):
    """A figure with coherence, magnitude (dB) and phase (deg) against log frequency.

    Parameters
    ----------
    title : str
        The figure's title.

    Returns
    -------
    fig : Figure
    axes : ndarray of Axes
        The coherence, magnitude and phase axes, top to bottom, sharing the frequency axis (rad/s).
    """
    fig = Figure(figsize=(8, 9), constrained_layout=True)
    axes = fig.subplots(3, 1, sharex=True)
    fig.suptitle(title)
    axes[0].set_ylabel("coherence γ²")
    axes[1].set_ylabel("magnitude (dB)")
    axes[2].set_ylabel("phase (deg)")
    axes[2].set_xlabel("ω (rad/s)")
    for ax in axes:
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    return fig, axes


def bode_figure(case) -> Figure:
    """One case: coherence, measured H1 and the fit, the fit band shaded (figures 6.3-6.4).

    Parameters
    ----------
    case : CaseIdentification
        A case with a frequency response, a fit and its time-domain check.
    """
    frf, fit = case.frf, case.fit
    fig, axes = bode_axes(f"{case.name}: J = {fit.cost:.3g}, TIC = {case.check.tic:.3f}"
                          + ("  (flagged)" if case.flags else ""))
    w = frf.omega_rad_s
    low, high = fit.band_rad_s
    for ax in axes:
        ax.axvspan(low, high, color="#eeeeee", zorder=0)
    axes[0].plot(w, frf.coherence, "k.-", ms=3)
    axes[0].set_ylim(0, 1.05)
    axes[1].plot(w, frf.magnitude_db, "k.", ms=3, label="measured H1")
    axes[2].plot(w, frf.phase_deg, "k.", ms=3)
    if np.all(np.isfinite(fit.num)):
        T = fit.response(w)
        axes[1].plot(w, 20 * np.log10(np.abs(T)), "r-", label="fit")
        phase = np.degrees(np.unwrap(np.angle(T)))
        # Shift by whole turns onto the measured phase, which is unwrapped from its own start.
        phase += 360 * np.round((frf.phase_deg[0] - phase[0]) / 360)
        axes[2].plot(w, phase, "r-")
    axes[1].legend(loc="lower left")
    return fig


def all_cases_figure(cases) -> Figure:
    """Every case's coherence, magnitude and phase together (figure 6.9).

    Parameters
    ----------
    cases : sequence of CaseIdentification
        Cases with a frequency response (the result's fitted cases).
    """
    fig, axes = bode_axes("every case: measured frequency responses")
    for c in cases:
        w = c.frf.omega_rad_s
        axes[0].plot(w, c.frf.coherence, lw=1)
        axes[1].plot(w, c.frf.magnitude_db, lw=1, label=c.name)
        axes[2].plot(w, c.frf.phase_deg, lw=1)
    axes[1].legend(fontsize=6, ncol=2, loc="lower left")
    return fig


def time_check_figure(cases, columns: int = 3) -> Figure:
    """Measured and predicted velocity of every case, means removed, with TIC (figure 6.10).

    Parameters
    ----------
    cases : sequence of CaseIdentification
        Cases with a time-domain check (the result's fitted cases).
    columns : int
        Panels per row of the grid.
    """
    rows = int(np.ceil(len(cases) / columns))
    fig = Figure(figsize=(12, 2.2 * rows), constrained_layout=True)
    axes = fig.subplots(rows, columns, squeeze=False)
    fig.suptitle("time-domain verification: measured (black) and fitted model (red), means removed")
    for ax, c in zip(axes.ravel(), cases):
        ax.plot(c.check.t_s, c.check.y, "k-", lw=0.6)
        ax.plot(c.check.t_s, c.check.y_hat, "r-", lw=0.6)
        ax.set_title(f"{c.name}: TIC {c.check.tic:.3f}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in axes.ravel()[len(cases):]:
        ax.axis("off")
    return fig


def family_figure(family) -> Figure:
    """The family's Bode plots and unit-step responses (figures 6.12-6.13).

    Parameters
    ----------
    family : PlantFamily
        The identified family (m/s per V); each member is drawn, labelled by its case name.
    """
    from scipy import signal as sps

    fig = Figure(figsize=(8, 10), constrained_layout=True)
    axes = fig.subplots(3, 1)
    fig.suptitle(f"plant family: {len(family.case_names)} transfer functions")
    w = FAMILY_OMEGA_RAD_S
    for name, num, den in zip(family.case_names, family.num, family.den):
        T = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
        axes[0].semilogx(w, 20 * np.log10(np.abs(T)), lw=1, label=name)
        axes[1].semilogx(w, np.degrees(np.unwrap(np.angle(T))), lw=1)
        t, y = sps.step((num, den), T=FAMILY_STEP_T_S)
        axes[2].plot(t, y, lw=1)
    axes[0].set_ylabel("magnitude (dB)")
    axes[1].set_ylabel("phase (deg)")
    axes[1].set_xlabel("ω (rad/s)")
    axes[2].set_ylabel("velocity per volt (m/s)")
    axes[2].set_xlabel("t (s), unit step")
    axes[0].legend(fontsize=6, ncol=2)
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    return fig
