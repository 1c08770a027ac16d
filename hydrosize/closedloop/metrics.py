"""Step-response metrics of one closed-loop run (reference steps from rest)."""
from __future__ import annotations

import numpy as np

__all__ = ["step_metrics"]


def step_metrics(t_s, reference_m_s, velocity_m_s, command_v, saturated, jerk_m_s3, step_time_s,
                 settling_band=0.02, envelope=None) -> dict:
    """Metrics of a response to a reference step of size ``reference_m_s[-1]``.

    Parameters
    ----------
    t_s, velocity_m_s, command_v, saturated, jerk_m_s3 : ndarray
        The run, sampled at the controller rate.
    reference_m_s : ndarray
        The reference (before the prefilter).
    step_time_s : float
        When the step was applied.
    settling_band : float
        Settling band as a fraction of the step.
    envelope : tuple of ndarray, optional
        ``(lower, upper)`` bounds on the response (m/s) at ``t_s``, the
        step responses of T_L and T_U scaled by the step.

    Returns
    -------
    dict
        ``rise_time_s`` (10 to 90 %), ``settling_time_s`` (last entry into the
        band, from the step), ``overshoot_pct``, ``steady_state_error_m_s``
        (mean over the last 10 % of the run), ``rms_error_m_s``,
        ``peak_command_v``, ``rms_command_v``, ``saturation_time_s``,
        ``rms_jerk_m_s3``, and ``inside_envelope`` with
        ``envelope_violation_m_s`` when an envelope is given.
    """
    after = t_s >= step_time_s
    t, v = t_s[after] - step_time_s, velocity_m_s[after]
    target = float(reference_m_s[-1])
    size = abs(target)
    direction = np.sign(target)
    progress = direction * v / size  # 0 at rest, 1 on target
    dt = float(t_s[1] - t_s[0])

    def first_crossing(level):
        hits = np.nonzero(progress >= level)[0]
        return float(t[hits[0]]) if hits.size else np.nan

    outside = np.nonzero(np.abs(progress - 1.0) > settling_band)[0]
    settled = np.nan if outside.size and outside[-1] == progress.size - 1 else (
        float(t[outside[-1] + 1]) if outside.size else 0.0)
    tail = max(1, progress.size // 10)
    metrics = {
        "rise_time_s": first_crossing(0.9) - first_crossing(0.1),
        "settling_time_s": settled,
        "overshoot_pct": max(0.0, float(progress.max() - 1.0) * 100.0),
        "steady_state_error_m_s": float(target - v[-tail:].mean()),
        "rms_error_m_s": float(np.sqrt(np.mean((reference_m_s[after] - v) ** 2))),
        "peak_command_v": float(np.max(np.abs(command_v))),
        "rms_command_v": float(np.sqrt(np.mean(command_v ** 2))),
        "saturation_time_s": float(np.count_nonzero(saturated) * dt),
        "rms_jerk_m_s3": float(np.sqrt(np.mean(jerk_m_s3 ** 2))),
    }
    if envelope is not None:
        # Scaled by a negative step the bounds swap; take them pointwise.
        lower, upper = np.minimum(*envelope)[after], np.maximum(*envelope)[after]
        worst = float(np.max(np.maximum(lower - v, v - upper)))
        metrics["envelope_violation_m_s"] = max(0.0, worst)
        # The settling band's tolerance absorbs sampling and ripple.
        metrics["inside_envelope"] = bool(worst <= settling_band * size)
    return metrics
