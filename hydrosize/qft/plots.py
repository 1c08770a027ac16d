"""Figures of a QFT design (thesis figures 6.14-6.20, and the Nichols chart and
|S|, |T| figures a QFT practitioner expects), drawn from a
:class:`~hydrosize.qft.result.QftResult` as matplotlib Figures.

Lines that a test (or a reader) needs to find carry a ``gid``: ``bound:<k>:<g>:<low|high>``
(the composite bound at design frequency k, interval g), ``m_contour:<M>``,
``nominal_loop``, ``design_frequency:<k>``, ``design_frequencies:<with|without>``,
``T_plant:<i>``, ``S_plant:<i>``, ``T_spec:<j>:<name>``, ``S_spec:<j>:<name>``.
"""
from __future__ import annotations

import numpy as np
from matplotlib import colormaps
from matplotlib.figure import Figure

from hydrosize.qft.requirements import KINDS

__all__ = ["NICHOLS_LOOP_POINTS", "S_SPEC_KINDS", "STANDARD_M_CONTOURS_DB", "T_SPEC_KINDS",
           "bounds_figure", "broken_at_wraps", "closed_loop_figure", "family_closed_loops",
           "into_nichols_window", "loop_figure", "m_contour", "nichols_figure", "nichols_frequency_rad_s",
           "nominal_loop", "sampled_closed_loops", "sensitivity_figure", "templates_figure", "tracking_time_figure",
           "wrap_phase_deg"]

#: Closed-loop magnitudes |T| (dB) of the M-contours every Nichols chart shows, besides the spec's.
STANDARD_M_CONTOURS_DB = (1.0, 3.0, 6.0, 12.0)
#: Points of the dense frequency grid of the nominal loop drawn on the Nichols chart.
NICHOLS_LOOP_POINTS = 800
#: Kinds of spec drawn against |T| and against |S| in the sensitivity figure.
T_SPEC_KINDS = tuple(kind for kind, numerator in KINDS.items() if numerator == "L")
S_SPEC_KINDS = tuple(kind for kind, numerator in KINDS.items() if numerator == "1")


def _axes(rows=1, cols=1, size=(8, 5), layout=None):
    fig = Figure(figsize=size, layout=layout)
    return fig, fig.subplots(rows, cols, squeeze=False)


def _colours(count):
    return colormaps["viridis"].resampled(max(count, 2))


def _db(x):
    with np.errstate(divide="ignore"):
        return 20 * np.log10(np.abs(x))


def into_nichols_window(phase_deg, reference_deg) -> np.ndarray:
    """``phase_deg`` shifted by the whole turns that bring ``reference_deg`` into (-360, 0]:
    a template moves as one, so it is never drawn detached from its own points.

    Parameters
    ----------
    phase_deg : array_like
        Phases, deg (e.g. one template's points).
    reference_deg : float or array_like
        The phase that sets the shift (e.g. the template's nominal point), deg; broadcast with
        ``phase_deg``.

    >>> into_nichols_window(np.array([-375.0, -365.0, -350.0]), -365.0).tolist()
    [-15.0, -5.0, 10.0]
    """
    turns = np.ceil(np.asarray(reference_deg, dtype=float) / 360.0)
    return np.asarray(phase_deg, dtype=float) - 360.0 * turns


def wrap_phase_deg(phase_deg) -> np.ndarray:
    """Each phase (deg) shifted by whole turns into the Nichols window (-360, 0].

    The wrapped value of a point does not depend on how its curve was
    unwrapped, so a line and its markers wrapped here always agree.

    Parameters
    ----------
    phase_deg : array_like
        Phases, deg.

    >>> wrap_phase_deg(np.array([10.0, 0.0, -360.0, -370.0, -720.0])).tolist()
    [-350.0, 0.0, 0.0, -10.0, 0.0]
    """
    return into_nichols_window(phase_deg, phase_deg)


def broken_at_wraps(phase_deg, magnitude_db) -> tuple[np.ndarray, np.ndarray]:
    """A Nichols curve in the window with a nan inserted wherever it wraps.

    Parameters
    ----------
    phase_deg : array_like, shape (m,)
        The curve's phase in any turn, deg (consecutive points closer than 180 deg).
    magnitude_db : array_like, shape (m,)
        Its magnitude, dB.

    Returns
    -------
    phase_deg, magnitude_db : ndarray, shape (m + breaks,)
        Phases in (-360, 0], with (nan, nan) between two points where the
        wrapped curve jumps a turn, so no line is drawn across the chart.
    """
    phase = wrap_phase_deg(phase_deg)
    magnitude = np.asarray(magnitude_db, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(phase)) > 180.0) + 1
    return np.insert(phase, jumps, np.nan), np.insert(magnitude, jumps, np.nan)


def m_contour(closed_loop_magnitude, points: int = 721) -> tuple[np.ndarray, np.ndarray]:
    """The M-contour |L/(1+L)| = M on the Nichols plane.

    In the L plane it is the circle of centre -M^2/(M^2-1) and radius
    M/|M^2-1| (parametrised here, so every point is on it exactly); for
    M > 1 it is a closed curve around the critical point (-180 deg, 0 dB).

    Parameters
    ----------
    closed_loop_magnitude : float
        M, linear, not 1 (|T| = 1 is the straight line Re L = -1/2).
    points : int
        Points along the circle (first and last the same).

    Returns
    -------
    phase_deg, magnitude_db : ndarray
        Open-loop phase in (-360, 0] (deg) and magnitude 20 log10 |L| (dB),
        nan-broken where a contour for M < 1 wraps the window.
    """
    m = float(closed_loop_magnitude)
    if m <= 0 or m == 1:
        raise ValueError(f"an M-contour needs M > 0 and M != 1, not {m}")
    centre = -m * m / (m * m - 1)
    radius = m / abs(m * m - 1)
    loop = centre + radius * np.exp(1j * np.linspace(0.0, 2 * np.pi, points))
    # Measured from -180 deg: the M > 1 circle lies in the left half plane, so this phase is continuous.
    phase = -180.0 + np.degrees(np.angle(-loop))
    return broken_at_wraps(phase, _db(loop))


def _draw_bounds(ax, bound, colours, label=True):
    """Both edges of every forbidden interval of ``bound`` at each design frequency, one colour each."""
    for k, w in enumerate(bound.frequency_rad_s):
        labelled = not label
        for g in range(bound.low_db.shape[-1]):
            for side, edge in (("low", bound.low_db[k, :, g]), ("high", bound.high_db[k, :, g])):
                y = np.where(np.isfinite(edge), edge, np.nan)
                if np.isnan(y).all():  # an unused interval slot or a one-sided edge at +-inf
                    continue
                ax.plot(bound.phase_deg[k], y, color=colours(k), lw=1, gid=f"bound:{k}:{g}:{side}",
                        label=None if labelled else f"{w:.3g} rad/s")
                labelled = True


def nichols_frequency_rad_s(result) -> np.ndarray:
    """The dense grid (rad/s) of the nominal loop on the Nichols chart: the analysis grid's span, log-spaced.

    Parameters
    ----------
    result : QftResult
        The design; its analysis grid sets the span.
    """
    grid = result.analysis.frequency_rad_s
    return np.geomspace(grid[0], grid[-1], NICHOLS_LOOP_POINTS)


def nominal_loop(result, frequency_rad_s, with_controller: bool) -> np.ndarray:
    """The nominal plant's response P_0(jw), times C(jw) when ``with_controller``.

    Parameters
    ----------
    result : QftResult
    frequency_rad_s : array_like
        rad/s.
    with_controller : bool
        L_0 = C P_0 (True) or P_0 alone (False).

    Returns
    -------
    ndarray of complex
    """
    family = result.analysis_family
    w = np.asarray(frequency_rad_s, dtype=float)
    p0 = family.response(w)[family.nominal_index]
    return p0 * result.controller.response(w) if with_controller else p0


def _draw_nominal_loop(ax, result, with_controller: bool, colours=None):
    """The nominal loop on a dense grid and its points at the design frequencies (one colour each
    when ``colours`` is given, else red); returns the design points' magnitudes, dB."""
    loop = nominal_loop(result, nichols_frequency_rad_s(result), with_controller)
    phase, magnitude = broken_at_wraps(np.degrees(np.unwrap(np.angle(loop))), _db(loop))
    ax.plot(phase, magnitude, "k-", lw=1.2, gid="nominal_loop", label="L_0 = C P_0" if with_controller else "P_0")
    at = result.template.frequency_rad_s
    # The template's nominal is the plant the bounds are relative to (the analysis family's nominal too).
    design = result.template.nominal * (result.controller.response(at) if with_controller else 1.0)
    design_phase, design_db = wrap_phase_deg(np.degrees(np.angle(design))), _db(design)
    if colours is None:
        ax.plot(design_phase, design_db, "ro", ms=4, label="design frequencies",
                gid=f"design_frequencies:{'with' if with_controller else 'without'}")
    else:
        for k, w in enumerate(at):
            # The legend names each frequency here: every design frequency has a point, not always a bound.
            ax.plot(design_phase[k], design_db[k], "o", ms=6, color=colours(k), mec="k", mew=0.6,
                    gid=f"design_frequency:{k}", label=f"{w:.3g} rad/s")
    return design_db


def templates_figure(result) -> Figure:
    """The plant templates at the in-band design frequencies, nominal marked (figure 6.14).

    Parameters
    ----------
    result : QftResult
        The design; its templates, and its tracking spec's band (every design frequency without one).
    """
    template = result.template
    w = template.frequency_rad_s
    in_band = result.tracking.applies(w) if result.tracking is not None else np.ones(w.size, bool)
    shown = np.flatnonzero(in_band)
    colours = _colours(shown.size)
    fig, ax = _axes()
    ax = ax[0, 0]
    nominal = template.nominal_index
    for j, k in enumerate(shown):
        # The stored phases may sit a turn away (Table 6.1's at 0.37 rad/s was drawn 360 deg off, detached).
        phase = into_nichols_window(template.phase_deg[k], template.phase_deg[k, nominal])
        ax.plot(phase, template.magnitude_db[k], ".", ms=3, color=colours(j), label=f"{w[k]:.3g} rad/s")
        ax.plot(phase[nominal], template.magnitude_db[k, nominal], "k+", ms=8)
    ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", title="Plant templates (+ nominal), cf. figure 6.14")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    return fig


def tracking_time_figure(result) -> Figure:
    """Step responses of the tracking bounds T_L and T_U (figure 6.15).

    Parameters
    ----------
    result : QftResult
        The design; its analysis's step responses of the bounds (an empty chart without a tracking spec).
    """
    a = result.analysis
    fig, ax = _axes()
    ax = ax[0, 0]
    if result.tracking is not None:
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U step")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L step")
        ax.legend()
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Tracking bounds in time, cf. figure 6.15")
    ax.grid(alpha=0.3)
    return fig


def bounds_figure(result) -> Figure:
    """The composite bounds at every design frequency (figure 6.16).

    Parameters
    ----------
    result : QftResult
        The design; its composite bounds.
    """
    composite = result.bounds.composite
    fig, ax = _axes(size=(9, 6))
    ax = ax[0, 0]
    _draw_bounds(ax, composite, _colours(composite.frequency_rad_s.size))
    ax.set(xlabel="nominal loop phase (deg)", ylabel="nominal loop magnitude (dB)", xlim=(-360, 0),
           title="Composite bounds at the design frequencies, cf. figure 6.16")
    ax.legend(fontsize=6, ncol=3)
    ax.grid(alpha=0.3)
    return fig


def loop_figure(result) -> Figure:
    """The nominal loop against the bounds without and with the controller (figures 6.17-6.18).

    Parameters
    ----------
    result : QftResult
        The design; its composite bounds, nominal plant and controller.
    """
    composite = result.bounds.composite
    colours = _colours(composite.frequency_rad_s.size)
    fig, axes = _axes(1, 2, size=(14, 6))
    # Which panel carries C is said, not read from its title ("with" is also in "without").
    panels = ((axes[0, 0], False, "without controller (P_0), cf. figure 6.17"),
              (axes[0, 1], True, "with the controller (L_0), cf. figure 6.18"))
    for ax, with_controller, title in panels:
        _draw_bounds(ax, composite, colours, label=False)
        _draw_nominal_loop(ax, result, with_controller)
        ax.set(xlabel="phase (deg)", ylabel="magnitude (dB)", xlim=(-360, 0), title=f"Nominal loop {title}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
    return fig


def _robust_stability_contours(result) -> list:
    """(M linear, label) of the robust-stability spec's |T| bounds: a constant weight's value,
    or the tightest value of a frequency-dependent one over the design frequencies."""
    out = []
    w = result.template.frequency_rad_s
    for req in result.requirements:
        if req.kind != "robust_stability":
            continue
        on = req.applies(w)
        if req.weight.constant is not None:
            m, how = float(req.weight.constant), ""
        elif on.any():
            m, how = float(req.weight.magnitude(w[on]).min()), ", tightest"
        else:
            continue
        if m != 1.0:
            out.append((m, f"|T| = {m:.3g} ({20 * np.log10(m):.2f} dB{how}): robust stability"))
    return out


def nichols_figure(result) -> Figure:
    """The Nichols chart of the design: M-contours, the composite bounds at each design frequency
    and the nominal loop L_0 = C P_0 with its design-frequency points in the bounds' colours.

    Parameters
    ----------
    result : QftResult
        The design; its composite bounds, nominal plant, controller and robust-stability spec.
    """
    composite = result.bounds.composite
    colours = _colours(composite.frequency_rad_s.size)
    # Constrained layout: the legend (one entry per design frequency) sits beside the chart, not on it.
    fig, ax = _axes(size=(13, 8), layout="constrained")
    ax = ax[0, 0]
    spec_contours = _robust_stability_contours(result)
    contour_db = []
    for m_db in STANDARD_M_CONTOURS_DB:
        phase, magnitude = m_contour(10 ** (m_db / 20))
        ax.plot(phase, magnitude, color="0.55", lw=0.8, ls=":", gid=f"m_contour:{10 ** (m_db / 20):.12g}")
        top = np.nanargmax(magnitude)
        ax.annotate(f"{m_db:g} dB", (phase[top], magnitude[top]), fontsize=6, color="0.4", ha="center",
                    va="bottom")
        contour_db.append(magnitude)
    for m, label in spec_contours:
        phase, magnitude = m_contour(m)
        # Dashed and above the bounds: at high frequency the robust-stability bound is this contour.
        ax.plot(phase, magnitude, "r--", lw=1.8, zorder=4, gid=f"m_contour:{m:.12g}", label=label)
        contour_db.append(magnitude)
    ax.plot(-180.0, 0.0, "k+", ms=10, mew=1.5)
    _draw_bounds(ax, composite, colours, label=False)
    design_db = _draw_nominal_loop(ax, result, True, colours)
    # The view holds the bounds, the contours and the loop at the design frequencies; the dense loop
    # runs on beyond them (to hundreds of dB below) and is clipped rather than squeezing the chart.
    finite = np.concatenate([x[np.isfinite(x)].ravel() for x in
                             (composite.low_db, composite.high_db, design_db, *contour_db)])
    low, high = finite.min(), finite.max()
    pad = 0.08 * (high - low) + 3.0
    ax.set(xlabel="open-loop phase (deg)", ylabel="open-loop magnitude (dB)", xlim=(-360, 0),
           ylim=(low - pad, high + pad), xticks=np.arange(-360, 1, 45),
           title="Nichols chart: M-contours, composite bounds and L_0 at the design frequencies")
    ax.legend(fontsize=7, ncol=1 + composite.frequency_rad_s.size // 24, loc="upper left",
              bbox_to_anchor=(1.01, 1.0), title="bounds and L_0 at", title_fontsize=7)
    ax.grid(alpha=0.3)
    return fig


def family_closed_loops(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|T_i| and |S_i| of every analysis plant with the controller, on the analysis grid.

    Parameters
    ----------
    result : QftResult

    Returns
    -------
    frequency_rad_s : ndarray, shape (m,)
        The analysis grid, rad/s.
    complementary_db, sensitivity_db : ndarray, shape (n, m)
        20 log10 |L_i/(1+L_i)| and 20 log10 |1/(1+L_i)|, dB, L_i = C P_i.
    """
    w = result.analysis.frequency_rad_s
    loops = result.controller.response(w)[None, :] * result.analysis_family.response(w)
    return w, _db(loops / (1 + loops)), _db(1 / (1 + loops))


def sampled_closed_loops(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """|T_i| and |S_i| of the loop that runs: C(z) on each analysis plant's zero-order-hold
    equivalent, on the analysis grid below the Nyquist frequency.

    Parameters
    ----------
    result : QftResult
        A design with ``discretise`` (its ``controller_discrete``).

    Returns
    -------
    frequency_rad_s : ndarray, shape (m,)
        The analysis grid below Nyquist, rad/s.
    complementary_db, sensitivity_db : ndarray, shape (n, m)
        20 log10 |L_i/(1+L_i)| and 20 log10 |1/(1+L_i)|, dB, L_i = C(z) P_i(z), z = e^(j w T).
    """
    from hydrosize.qft.discretise import _zoh_plants

    controller = result.controller_discrete
    ts = controller.sample_time_s
    w = result.analysis.frequency_rad_s
    w = w[w < np.pi / ts * (1 - 1e-9)]
    z = np.exp(1j * w * ts)
    plants = np.array([np.polyval(n, z) / np.polyval(d, z) for (n, d), _ in _zoh_plants(result.analysis_family, ts)])
    loops = controller.response(w)[None, :] * plants
    return w, _db(loops / (1 + loops)), _db(1 / (1 + loops))


def _draw_family(ax, w, values_db, nominal, prefix, name):
    """One thin line per plant, the nominal's bold on top."""
    others = [i for i in range(values_db.shape[0]) if i != nominal]
    for i in others:
        ax.semilogx(w, values_db[i], color="0.6", lw=0.4, alpha=0.6, gid=f"{prefix}_plant:{i}",
                    label=f"{name} over the {values_db.shape[0]} plants" if i == others[0] else None)
    ax.semilogx(w, values_db[nominal], "k-", lw=1.2, gid=f"{prefix}_plant:{nominal}", label=f"nominal {name}")


def _draw_specs(ax, result, w, kinds, prefix) -> list:
    """The specs of ``kinds`` as bold lines over the frequencies where each applies; their values, dB."""
    drawn = []
    for j, req in enumerate(result.requirements):
        on = req.applies(w)
        if req.kind in kinds and on.any():
            weight_db = _db(req.weight.magnitude(w[on]))
            ax.semilogx(w[on], weight_db, lw=2.5, color=("r", "b", "m")[len(drawn) % 3],
                        gid=f"{prefix}_spec:{j}:{req.name}", label=f"{req.name.replace('_', ' ')} bound")
            drawn.append(weight_db)
    return drawn


def sensitivity_figure(result) -> Figure:
    """|T_i| and |S_i| over the analysis family against the robust-stability and sensitivity specs.

    Parameters
    ----------
    result : QftResult
        The design; its controller, analysis family and requirements.
    """
    w, t_db, s_db = family_closed_loops(result)
    sampled = sampled_closed_loops(result) if result.sampled is not None else None
    nominal = result.analysis_family.nominal_index
    fig, axes = _axes(1, 2, size=(14, 5))
    for k, (ax, values_db, prefix, name, kinds) in enumerate(((axes[0, 0], t_db, "T", "|T|", T_SPEC_KINDS),
                                                              (axes[0, 1], s_db, "S", "|S|", S_SPEC_KINDS))):
        _draw_family(ax, w, values_db, nominal, prefix, name)
        if sampled is not None:
            # The loop that runs (its verdict is the headline's): the worst plant at each frequency.
            ts = result.controller_discrete.sample_time_s
            ax.semilogx(sampled[0], np.max(sampled[1 + k], axis=0), color="tab:orange", lw=1.6, ls="--",
                        gid=f"{prefix}_sampled", label=f"sampled every {ts:g} s: worst plant (the loop that runs)")
        drawn = _draw_specs(ax, result, w, kinds, prefix)
        # Far below the peak the roll-off says nothing about a spec; keep the peak region and the specs in view.
        specs_db = np.concatenate(drawn) if drawn else np.zeros(0)
        specs_db = specs_db[np.isfinite(specs_db)]
        shown_db = values_db if sampled is None else np.concatenate([values_db.ravel(), sampled[1 + k].ravel()])
        peak = float(np.max(np.append(specs_db, np.nanmax(shown_db))))
        bottom = float(np.min(np.append(specs_db, max(float(np.nanmin(values_db)), peak - 80.0))))
        unbounded = "" if drawn else f" (no {name} spec)"
        ax.set(xlabel="frequency (rad/s)", ylabel=f"{name} (dB)", ylim=(bottom - 3, peak + 6),
               title=f"{name} = |{'L/(1+L)' if prefix == 'T' else '1/(1+L)'}| over the family{unbounded}")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3, which="both")
    return fig


def closed_loop_figure(result) -> Figure:
    """The family's closed-loop step and frequency envelopes against the tracking bounds (figures 6.19-6.20).

    Parameters
    ----------
    result : QftResult
        The design; its analysis's envelopes and its tracking spec.
    """
    a = result.analysis
    tracking = result.tracking
    fig, axes = _axes(1, 2, size=(14, 5))
    ax = axes[0, 0]
    if tracking is not None:
        ax.fill_between(a.time_s, a.step_min, a.step_max, color="0.7", label="family")
        ax.plot(a.time_s, a.step_upper, "r--", label="T_U")
        ax.plot(a.time_s, a.step_lower, "b--", label="T_L")
        ax.legend()
    ax.set(xlabel="time (s)", ylabel="output (-)", title="Closed-loop steps F T_i, cf. figure 6.19")
    ax.grid(alpha=0.3)
    ax = axes[0, 1]
    w = a.frequency_rad_s
    ax.fill_between(w, a.closed_loop_min_db, a.closed_loop_max_db, color="0.7", label="family |F T_i|")
    if tracking is not None:
        ax.semilogx(w, 20 * np.log10(tracking.upper(w)), "r--", label="T_U")
        ax.semilogx(w, 20 * np.log10(tracking.lower(w)), "b--", label="T_L")
        for edge in (tracking.frequency_min_rad_s, tracking.frequency_max_rad_s):
            ax.axvline(edge, color="k", lw=0.5)
    ax.set_xscale("log")
    ax.set(xlabel="frequency (rad/s)", ylabel="magnitude (dB)", ylim=(-80, 10),
           title="Closed-loop frequency envelope, cf. figure 6.20")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    return fig


# Figure name (file suffix beside the artefact) -> how it is drawn.
