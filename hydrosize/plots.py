"""Figures of every artefact kind, in the spirit of the thesis's figures."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from hydrosize.artefacts import atomic_path  # noqa: E402
from hydrosize.simulation import SimulationResult  # noqa: E402

_QUADRANT_COLOURS = {1: "#d9ead3", 2: "#fff2cc", 3: "#f4cccc", 4: "#cfe2f3"}


def _shade_quadrants(ax, t, quadrant):
    """Background bands per operating quadrant (section 4)."""
    start = 0
    for i in range(1, len(t) + 1):
        if i == len(t) or quadrant[i] != quadrant[start]:
            q = int(quadrant[start])
            if q in _QUADRANT_COLOURS:
                ax.axvspan(t[start], t[i - 1], color=_QUADRANT_COLOURS[q], lw=0, zorder=0)
            start = i


def plot_simulation(result: SimulationResult, path, title: str = "") -> Path:
    """Command, displacement, velocity, acceleration, jerk, pressures and
    valve areas against time (figures 5.5-5.12), quadrants shaded."""
    t = result.t
    fig, axes = plt.subplots(7, 1, figsize=(9, 13), sharex=True, constrained_layout=True)
    panels = [
        ("command (V)", [(result.u, "u", "-")]),
        ("displacement (m)", [(result.x, "x", "-")]),
        ("velocity (m/s)", [(result.v, "v", "-")]),
        ("acceleration (m/s²)", [(result.a, "a", "-")]),
        (f"jerk (m/s³), RMS {result.rms_jerk:.4g}", [(result.jerk, "jerk", "-")]),
        ("pressure (MPa)", [(result.p_A / 1e6, "actuator A", "-"), (result.p_B / 1e6, "actuator B", ":"),
                            (result.p_a / 1e6, "pump a", "-"), (result.p_b / 1e6, "pump b", ":")]),
        ("valve area (mm²)", [(area * 1e6, name, ":" if name.endswith("_b") or "_b_" in name else "-")
                              for name, area in result.valves.items() if area.max() > 0]),
    ]
    for ax, (label, lines) in zip(axes, panels):
        _shade_quadrants(ax, t, result.quadrant)
        for values, name, style in lines:
            ax.plot(t, values, style, lw=0.9, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if len(lines) > 1:
            ax.legend(loc="upper right", fontsize=7, ncol=2)
    axes[-1].set_xlabel("time (s)")
    axes[0].set_title(title or f"configuration {result.configuration}; "
                      "shading: quadrant 1 green, 2 yellow, 3 red, 4 blue")
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def plot_optimization(artefact_path, path) -> list:
    """Figures of an optimization artefact: the objective against
    evaluations for every restart (figures 5.3-5.4), and before/after
    velocity, jerk and valve areas (figures 5.5-5.16).

    Parameters
    ----------
    artefact_path : path-like
        An ``optimize.h5``.
    path : path-like
        Stem of the figures: ``<stem>_history.png`` and ``<stem>_before_after.png``.

    Returns
    -------
    list of Path
    """
    import numpy as np

    from hydrosize.artefacts import open_artefact

    path = Path(path)
    with open_artefact(artefact_path, "optimization") as f:
        kinds = [k.decode() if isinstance(k, bytes) else str(k) for k in f["runs/kind"][()]]
        first = np.asarray(f["runs/first_eval"])
        objective = np.asarray(f["history/objective"])
        method = str(f.attrs["method"])
        baseline_objective = float(f.attrs["baseline_objective"])
        groups = [group for group in ("baseline", "optimised") if group in f]  # a diverged one is absent
        series = {group: {name: np.asarray(f[group][name]) for name in ("t", "v", "jerk", "quadrant")}
                  for group in groups}
        valves = {group: {name: np.asarray(data) for name, data in f[group]["valves"].items()} for group in groups}
        rms = {group: float(f[group].attrs["rms_jerk"]) for group in groups}
        incomplete = bool(f.attrs["incomplete"])
    written = []

    fig, ax = plt.subplots(figsize=(9, 5), constrained_layout=True)
    local = 0
    for i, kind in enumerate(kinds):
        last = first[i + 1] if i + 1 < len(kinds) else objective.size
        values = objective[first[i]:last]
        if kind == "projection" or values.size == 0:
            continue
        local += 1
        evaluations = np.arange(first[i], last) + 1
        ax.plot(evaluations, np.minimum.accumulate(values), lw=1.2,
                label=f"{kind} {local}: {values.min():.4g}")
    ax.axhline(baseline_objective, color="k", ls=":", lw=1, label=f"baseline {baseline_objective:.4g}")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("objective, best so far in the run (m/s³)")
    finite = objective[np.isfinite(objective)]
    if finite.size:
        ax.set_ylim(finite.min() * 0.97, max(baseline_objective, np.percentile(finite, 90)) * 1.05)
    ax.set_title(f"{method.upper()}: objective at every restart" + (" (incomplete)" if incomplete else ""))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper right")
    history = path.with_name(path.name + "_history.png")
    with atomic_path(history) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    written.append(history)

    fig, axes = plt.subplots(3, 2, figsize=(12, 9), sharex=True, constrained_layout=True)
    for column, group in enumerate(("baseline", "optimised")):
        if group not in series:
            axes[0, column].set_title(f"{group}: diverged")
            continue
        s = series[group]
        for ax in axes[:, column]:
            _shade_quadrants(ax, s["t"], s["quadrant"])
            ax.grid(alpha=0.3)
        axes[0, column].plot(s["t"], s["v"], lw=0.9)
        axes[0, column].set_title(f"{group}: RMS jerk {rms[group]:.4g} m/s³")
        axes[1, column].plot(s["t"], s["jerk"], lw=0.7)
        for name, area in valves[group].items():
            if area.max() > 0 and not name.startswith("relief"):
                axes[2, column].plot(s["t"], area * 1e6, lw=0.9, label=name)
        axes[2, column].legend(fontsize=7, ncol=2, loc="upper right")
        axes[2, column].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("velocity (m/s)")
    axes[1, 0].set_ylabel("jerk (m/s³)")
    axes[2, 0].set_ylabel("valve area (mm²)")
    before_after = path.with_name(path.name + "_before_after.png")
    with atomic_path(before_after) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    written.append(before_after)
    return written


def plot_operating_maps(maps, path) -> Path:
    """Velocity-oscillation amplitude over load × velocity for each circuit,
    side by side; cells that oscillate are marked (section 6.3's regions).

    Parameters
    ----------
    maps : list of hydrosize.opmap.OperatingMap
        The maps to draw, one panel each.
    path : path-like
        The PNG to write.

    Returns
    -------
    Path
    """
    import numpy as np
    from matplotlib.colors import LogNorm

    fig, axes = plt.subplots(1, len(maps), figsize=(5.5 * len(maps), 4.5), constrained_layout=True,
                             squeeze=False)
    finite = np.concatenate([m.oscillation_m_s[np.isfinite(m.oscillation_m_s)].ravel() for m in maps])
    top = max(float(finite.max()) * 1e3 if finite.size else 1.0, 1e-2)
    norm = LogNorm(vmin=max(top * 1e-4, 1e-3), vmax=top)
    image = None
    for ax, m in zip(axes[0], maps):
        values = np.clip(m.oscillation_m_s * 1e3, norm.vmin, None)
        image = ax.imshow(values, origin="lower", aspect="auto", cmap="magma_r", norm=norm)
        for i in range(m.loads_kg.size):
            for j in range(m.velocities_m_s.size):
                if m.failed[i, j]:
                    label = "diverged"
                elif m.oscillates[i, j]:
                    label = f"{m.oscillation_m_s[i, j] * 1e3:.3g}\nosc."
                else:
                    label = f"{m.oscillation_m_s[i, j] * 1e3:.2g}"
                ax.text(j, i, label, ha="center", va="center", fontsize=7,
                        color="white" if values[i, j] > norm.vmax ** 0.5 * norm.vmin ** 0.5 else "black")
        ax.set_xticks(range(m.velocities_m_s.size), [f"{v:+.3g}" for v in m.velocities_m_s])
        ax.set_yticks(range(m.loads_kg.size), [f"{w:g}" for w in m.loads_kg])
        ax.set_xlabel("reference velocity (m/s): − retract, + extend")
        ax.set_ylabel("attached mass (kg)")
        ax.set_title(f"{m.name}: configuration {m.configuration}")
    fig.colorbar(image, ax=axes[0].tolist(), label="velocity oscillation amplitude (mm/s)")
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def plot_closed_loop(result, path, title: str = "") -> Path:
    """Desired against actual velocity, error, command and displacement, all
    loads overlaid, extension and retraction side by side (figures
    6.21–6.26, 6.45–6.46); the T_L/T_U envelope shaded.

    Parameters
    ----------
    result : hydrosize.closedloop.run.ClosedLoopResult
        The runs.
    path : path-like
        The PNG to write.
    title : str
        Figure title.

    Returns
    -------
    Path
    """
    references = sorted({run.reference_step_m_s for run in result.runs}, key=lambda r: (abs(r), -r))
    fig, axes = plt.subplots(4, len(references), figsize=(4.2 * len(references), 10), sharex=True,
                             constrained_layout=True, squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    loads = sorted({run.load_kg for run in result.runs})
    for column, reference in enumerate(references):
        ax_v, ax_e, ax_u, ax_x = axes[:, column]
        for run in (r for r in result.runs if r.reference_step_m_s == reference):
            colour = colours[loads.index(run.load_kg) % len(colours)]
            label = f"{run.load_kg:g} kg" + ("" if run.status == "ok" else " (diverged)")
            ax_v.plot(run.t, run.v, color=colour, lw=0.9, label=label)
            ax_e.plot(run.t, run.error, color=colour, lw=0.8)
            ax_u.plot(run.t, run.command, color=colour, lw=0.8)
            ax_x.plot(run.t, run.x, color=colour, lw=0.9)
            if run.lower is not None and run.load_kg == loads[0]:
                ax_v.fill_between(run.t, run.lower, run.upper, color="0.85", zorder=0, label="T_L–T_U")
            if run.load_kg == loads[0]:
                ax_v.plot(run.t, run.reference, "k--", lw=0.8, label="desired")
        ax_v.set_title(f"{'extension' if reference > 0 else 'retraction'}, {reference:+g} m/s")
        for ax in axes[:, column]:
            ax.grid(alpha=0.3)
        ax_x.set_xlabel("time (s)")
    axes[0, 0].set_ylabel("velocity (m/s)")
    axes[1, 0].set_ylabel("error (m/s)")
    axes[2, 0].set_ylabel("command (V)")
    axes[3, 0].set_ylabel("displacement (m)")
    axes[0, -1].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title)
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


# --------------------------------------------------------------------------- identification
def _save(fig, path) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def _bode_axes(title):
    fig, axes = plt.subplots(3, 1, figsize=(8, 9), sharex=True, constrained_layout=True)
    fig.suptitle(title)
    axes[0].set_ylabel("coherence γ²")
    axes[1].set_ylabel("magnitude (dB)")
    axes[2].set_ylabel("phase (deg)")
    axes[2].set_xlabel("ω (rad/s)")
    for ax in axes:
        ax.set_xscale("log")
        ax.grid(True, which="both", alpha=0.3)
    return fig, axes


def plot_identification(result, stem) -> list:
    """Figures of an identification (chapter 6) beside ``stem``; returns their paths.

    ``<stem>_bode_<case>.png``: coherence, measured and fitted Bode per case
    (figures 6.3-6.4); ``<stem>_all_cases.png``: every case together (6.9);
    ``<stem>_time_check.png``: measured and predicted velocity (6.10);
    ``<stem>_family.png``: family Bode and step responses (6.12-6.13).
    """
    import numpy as np

    stem = Path(stem)
    written = []
    cases = [c for c in result.cases if c.frf is not None]
    for c in cases:
        frf, fit = c.frf, c.fit
        fig, axes = _bode_axes(f"{c.name}: J = {fit.cost:.3g}, TIC = {c.check.tic:.3f}"
                               + ("  (flagged)" if c.flags else ""))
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
            phase += 360 * np.round((frf.phase_deg[0] - phase[0]) / 360)
            axes[2].plot(w, phase, "r-")
        axes[1].legend(loc="lower left")
        written.append(_save(fig, f"{stem}_bode_{c.name}.png"))
    if cases:
        fig, axes = _bode_axes("every case: measured frequency responses")
        for c in cases:
            w = c.frf.omega_rad_s
            axes[0].plot(w, c.frf.coherence, lw=1)
            axes[1].plot(w, c.frf.magnitude_db, lw=1, label=c.name)
            axes[2].plot(w, c.frf.phase_deg, lw=1)
        axes[1].legend(fontsize=6, ncol=2, loc="lower left")
        written.append(_save(fig, f"{stem}_all_cases.png"))
        columns = 3
        rows = int(np.ceil(len(cases) / columns))
        fig, axes = plt.subplots(rows, columns, figsize=(12, 2.2 * rows), squeeze=False, constrained_layout=True)
        fig.suptitle("time-domain verification: measured (black) and fitted model (red), means removed")
        for ax, c in zip(axes.ravel(), cases):
            ax.plot(c.check.t_s, c.check.y, "k-", lw=0.6)
            ax.plot(c.check.t_s, c.check.y_hat, "r-", lw=0.6)
            ax.set_title(f"{c.name}: TIC {c.check.tic:.3f}", fontsize=8)
            ax.tick_params(labelsize=7)
        for ax in axes.ravel()[len(cases):]:
            ax.axis("off")
        written.append(_save(fig, f"{stem}_time_check.png"))
    family = result.family
    if family.case_names:
        import control

        fig, axes = plt.subplots(3, 1, figsize=(8, 10), constrained_layout=True)
        fig.suptitle(f"plant family: {len(family.case_names)} transfer functions")
        w = np.geomspace(0.1, 100, 400)
        t = np.linspace(0, 5, 500)
        for name, num, den in zip(family.case_names, family.num, family.den):
            T = np.polyval(num, 1j * w) / np.polyval(den, 1j * w)
            axes[0].semilogx(w, 20 * np.log10(np.abs(T)), lw=1, label=name)
            axes[1].semilogx(w, np.degrees(np.unwrap(np.angle(T))), lw=1)
            response = control.step_response(control.tf(num, den), t)
            axes[2].plot(response.time, np.squeeze(response.outputs), lw=1)
        axes[0].set_ylabel("magnitude (dB)")
        axes[1].set_ylabel("phase (deg)")
        axes[1].set_xlabel("ω (rad/s)")
        axes[2].set_ylabel("velocity per volt (m/s)")
        axes[2].set_xlabel("t (s), unit step")
        axes[0].legend(fontsize=6, ncol=2)
        for ax in axes:
            ax.grid(True, which="both", alpha=0.3)
        written.append(_save(fig, f"{stem}_family.png"))
    return written
