"""Quantities derived from a run: jerk and its RMS (eq. 5.4), quadrants (section 4)."""
import numpy as np

from hydrosize.sim.filters import butterworth_sos, sosfiltfilt

__all__ = ["jerk", "oscillation_cycles", "overlap_time_s", "quadrants", "rms", "theil_inequality"]


def jerk(acceleration_m_s2, sample_rate_hz, filter_kind="butterworth", cutoff_hz=50.0, order=2):
    """Jerk, m/s^3, from acceleration sampled at ``sample_rate_hz``.

    The acceleration (exact, from the state derivative) is low-passed by a
    zero-phase Butterworth filter (``filter_kind='butterworth'``; forward and
    backward, so no lag) and differentiated by second-order central
    differences (second-order one-sided at the ends).

    Parameters
    ----------
    acceleration_m_s2 : array_like
        Acceleration, m/s^2, at uniform samples.
    sample_rate_hz : float
        Rate of the samples, Hz.
    filter_kind : {'butterworth', 'none'}
        The low-pass before differentiating (``metrics.jerk_filter``); any
        other value than ``'butterworth'`` filters nothing, and so does a
        record of at most ``3 (order + 1)`` samples.
    cutoff_hz : float
        The filter's -3 dB frequency, Hz, below the Nyquist frequency.
    order : int
        The Butterworth filter's order.
    """
    a = np.asarray(acceleration_m_s2, dtype=float)
    if filter_kind == "butterworth" and a.size > 3 * (order + 1):
        a = sosfiltfilt(butterworth_sos(order, cutoff_hz, sample_rate_hz), a)
    if a.size < 2:
        return np.zeros_like(a)
    return np.gradient(a, 1.0 / sample_rate_hz, edge_order=2)


def rms(values) -> float:
    """Root mean square over the samples (eq. 5.4).

    Parameters
    ----------
    values : array_like
        The samples; none gives 0.
    """
    values = np.asarray(values, dtype=float)
    return float(np.sqrt(np.mean(values ** 2))) if values.size else 0.0


def quadrants(v_m_s, load_n, hydraulic_force_n, rest_velocity_m_s):
    """Operating quadrant per sample: 1-4 as in section 4, 0 at rest.

    1: extension, resistive; 2: extension, assistive; 3: retraction,
    resistive; 4: retraction, assistive. Resistive when the load F_L has
    the sign of the velocity; where F_L is zero (no load law, or no mass)
    the hydraulic force decides: the pump drives the motion (resistive)
    when the pressure force has the velocity's sign.

    Parameters
    ----------
    v_m_s : array_like
        Piston velocity per sample, m/s.
    load_n : array_like
        External load F_L per sample, N (positive opposes extension).
    hydraulic_force_n : array_like
        Pressure force on the piston ``p_A A_a - p_B A_b`` per sample, N.
    rest_velocity_m_s : float
        Samples with ``|v|`` below this speed are at rest (quadrant 0), m/s.
    """
    v = np.asarray(v_m_s, dtype=float)
    reference = np.where(np.asarray(load_n) != 0.0, load_n, hydraulic_force_n)
    resistive = np.sign(reference) == np.sign(v)
    extending = v > 0
    quadrant = np.where(extending, np.where(resistive, 1, 2), np.where(resistive, 3, 4))
    quadrant[np.abs(v) < rest_velocity_m_s] = 0
    return quadrant.astype(np.int8)


def theil_inequality(y, y_hat) -> float:
    """TIC = rms(y - y_hat) / (rms y + rms y_hat); 0 is a perfect match, 1 no match.

    Parameters
    ----------
    y, y_hat : ndarray
        The reference and the compared series, same shape and unit.
    """
    rms = lambda a: float(np.sqrt(np.mean(np.square(a))))  # noqa: E731
    return rms(y - y_hat) / max(rms(y) + rms(y_hat), 1e-300)


def oscillation_cycles(t_s, v_m_s, u_v, direction, min_frequency_hz=5.0, threshold_m_s=2e-3) -> int:
    """Velocity oscillations while the command moves one way: the count the
    thesis gives for its zoomed velocity plots (section 5.5.1: "17 to 10").

    Counts the peaks above ``threshold_m_s`` of the velocity high-passed at
    ``min_frequency_hz`` (zero-phase, second order: the command's own ramps
    are slower), at samples where ``sign(u) == direction`` (-1 retraction,
    +1 extension).

    Parameters
    ----------
    t_s : array_like
        Time of each sample, s (uniform: the rate is taken from the first two).
    v_m_s : array_like
        Piston velocity, m/s; fewer than 16 samples count no cycle.
    u_v : array_like
        Pump command, V, at the same samples.
    direction : int
        +1 counts peaks while the command extends, -1 while it retracts.
    min_frequency_hz : float
        Cut-off of the high-pass, Hz, below the Nyquist frequency.
    threshold_m_s : float
        Least height of a counted peak of the high-passed velocity, m/s.
    """
    from scipy import signal as sps

    t = np.asarray(t_s, dtype=float)
    v = np.asarray(v_m_s, dtype=float)
    if v.size < 16:
        return 0
    rate = 1.0 / (t[1] - t[0])
    high = sosfiltfilt(butterworth_sos(2, min_frequency_hz, rate, kind="high"), v)
    peaks, _ = sps.find_peaks(high, height=threshold_m_s)
    return int(np.sum(np.sign(np.asarray(u_v)[peaks]) == direction))


def overlap_time_s(t_s, area_a_m2, area_b_m2) -> float:
    """Time both valves of a pair are open together, s (Fig. 5.9's 'area overlapping').

    Parameters
    ----------
    t_s : array_like
        Time of each sample, s (uniform: the step is taken from the first two).
    area_a_m2, area_b_m2 : array_like
        Opening areas of the two valves at those samples, m^2 (open where above zero).
    """
    t = np.asarray(t_s, dtype=float)
    both = (np.asarray(area_a_m2) > 0) & (np.asarray(area_b_m2) > 0)
    return float(np.sum(both) * (t[1] - t[0])) if t.size > 1 else 0.0
