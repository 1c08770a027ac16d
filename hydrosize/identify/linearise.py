"""The nonlinear model linearised about a steady motion, for one-directional plants.

A chirp on the nonlinear model about a mean velocity is limited by the stroke
(about 14 s at 0.03 m/s) and by the circuit's own nonlinearity, so its fits are
poor (docs/identify.md). The linearisation instead freezes the circuit where
the piston passes a position at the mean speed: the Jacobian of the right-hand
side there is a linear plant that a chirp of any length can excite, and the
same identification chain fits it. Its family is the small-signal plant of one
direction, which is what a scheduled controller is designed for.

>>> from hydrosize import load_case
>>> from hydrosize.identify.linearise import linearise, operating_point
>>> spec = load_case("configs/cbv_high_load.yaml").spec
>>> point = operating_point(spec, "extension", 0.01)
>>> plant = linearise(point)

Below the pump's lag the velocity follows the command by the pump's flow gain over the cap area:

>>> pump, actuator = spec.circuit.pump, spec.circuit.actuator
>>> round(float(abs(plant.response([0.1])[0])) / (pump.flow_gain_m3_s_per_v / actuator.cap_area_m2), 2)
1.0
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, signal

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.circuits.rhs import circuit_rhs
from hydrosize.errors import UserError
from hydrosize.sim.integrate import typical_state

__all__ = ["COMMAND_STEP_V", "RELATIVE_STEP", "STEADY_SPREAD", "STEADY_WINDOW_S", "TYPICAL_STATE",
           "linearise", "LinearisedPlant", "operating_point", "OperatingPoint"]

# Before the position, the velocity must have stayed within this share of its mean over
# STEADY_WINDOW_S: otherwise the circuit is still accelerating or oscillates (a chattering
# POCV) and a linearisation at one instant stands for nothing.
STEADY_SPREAD = 0.05
STEADY_WINDOW_S = 1.0

# Central-difference steps, relative to each state's typical size (x m, v m/s, p_A Pa, p_B Pa,
# Q_pump m^3/s, p_a Pa, p_b Pa).
TYPICAL_STATE = np.array([0.1, 0.1, 1e6, 1e6, 1e-4, 1e6, 1e6])
RELATIVE_STEP = 1e-6
COMMAND_STEP_V = 1e-4


@dataclass
class OperatingPoint:
    """Where the circuit is linearised: steady motion through a position.

    Attributes
    ----------
    direction : str
        ``extension`` or ``retraction``.
    state : ndarray
        The circuit state as the piston passes ``position_m``.
    command_v : float
        The constant pump command that holds the motion, V.
    parameters : ndarray
        The circuit's parameter vector.
    position_m : float
        Where the piston is, m from mid-stroke.
    speed_spread : float
        Largest deviation of the velocity from its mean over the last
        :data:`STEADY_WINDOW_S` before the position, as a share of the mean.
    """

    direction: str
    state: np.ndarray
    command_v: float
    parameters: np.ndarray
    position_m: float
    speed_spread: float

    @property
    def velocity_m_s(self) -> float:
        """The piston's velocity there, m/s."""
        return float(self.state[L.V])

    @property
    def steady(self) -> bool:
        """Whether the motion is steady (:data:`STEADY_SPREAD`)."""
        return bool(self.speed_spread <= STEADY_SPREAD)

    def describe(self) -> str:
        """One line: direction, speed, position and steadiness."""
        return (f"{self.direction} at {self.velocity_m_s:+.4g} m/s through x = {self.position_m:+.3g} m "
                f"(command {self.command_v:+.3g} V; the speed varied {100 * self.speed_spread:.2g} % over the last "
                f"{STEADY_WINDOW_S:g} s)")


@dataclass
class LinearisedPlant:
    """``dx/dt = A x + B u``, ``v = C x``: the circuit about an operating point.

    Attributes
    ----------
    A, B, C : ndarray
        State-space matrices; the state is the circuit's (``parameters.state_names``), the
        input the pump command (V), the output the piston velocity (m/s).
    point : OperatingPoint
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    point: OperatingPoint

    def response(self, omega_rad_s) -> np.ndarray:
        """Velocity per command, ``C (j w I - A)^-1 B``, m/s per V.

        Parameters
        ----------
        omega_rad_s : float or array_like
            Frequencies, rad/s.
        """
        n = self.A.shape[0]
        return np.array([(self.C @ np.linalg.solve(1j * w * np.eye(n) - self.A, self.B)).item()
                         for w in np.atleast_1d(omega_rad_s)])

    def simulate(self, dt_s: float, du_v) -> np.ndarray:
        """The velocity's change under a command change sampled every ``dt_s``, held
        between samples (zero-order hold), from the operating point.

        Parameters
        ----------
        dt_s : float
            Sample interval of ``du_v``, s.
        du_v : array_like
            Command change from the operating point's command, V, one value per sample.

        Returns
        -------
        ndarray
            Velocity change from the operating point's velocity, m/s, at the same samples.
        """
        n = self.A.shape[0]
        # The exact ZOH discretisation.
        augmented = np.zeros((n + 1, n + 1))
        augmented[:n, :n], augmented[:n, n:] = self.A * dt_s, self.B * dt_s
        phi = linalg.expm(augmented)
        # Mode by mode (each a first-order recursion run by lfilter in C): a 7th-order polynomial
        # filter near z = 1 would lose its digits, and a state-space loop in Python is slow.
        poles, modes = np.linalg.eig(phi[:n, :n])
        if np.linalg.cond(modes) > 1e10:  # nearly defective: step the state instead
            return signal.dlsim((phi[:n, :n], phi[:n, n:], self.C, np.zeros((1, 1)), dt_s), du_v)[1][:, 0]
        inputs = np.linalg.solve(modes, phi[:n, n:])[:, 0]
        outputs = (self.C @ modes)[0]
        du_v = np.asarray(du_v, dtype=float)
        dv = np.zeros(du_v.size, dtype=complex)
        for pole, b, c in zip(poles, inputs, outputs):
            dv += c * signal.lfilter([0.0, b], [1.0, -pole], du_v)
        return dv.real


def operating_point(spec, direction: str, mean_speed_m_s: float, position_m: float = 0.0,
                    stroke_margin_m: float = 0.02) -> OperatingPoint:
    """Run the nonlinear model at a constant command from the far end of the stroke until
    the piston passes ``position_m``; the state there.

    The command is the one that would hold ``mean_speed_m_s`` by the pump's flow gain (``v A /
    k_pmp``, the cap side extending and the rod side retracting), its dead band
    compensated, as a one-directional chirp's offset. The speed reached is the circuit's own
    (leakage, or the pump metering the other side, moves it): the point's ``velocity_m_s``
    says what it is, and :meth:`OperatingPoint.describe` names it.

    Parameters
    ----------
    spec : CaseSpec
        The circuit, load and solver.
    direction : {"extension", "retraction"}
    mean_speed_m_s : float
    position_m : float
        Where to linearise, m from mid-stroke.
    stroke_margin_m : float
        The run starts this far from the end stop.

    Returns
    -------
    OperatingPoint

    Raises
    ------
    UserError
        The position is not inside the travel, or the piston did not reach it.
    """
    from hydrosize.simulation.run import run_kernel
    from hydrosize.specs.circuit import InitialSpec

    circuit = spec.circuit
    sign = 1.0 if direction == "extension" else -1.0
    area = circuit.actuator.cap_area_m2 if sign > 0 else circuit.actuator.rod_side_area_m2
    command_v = sign * (mean_speed_m_s * area / circuit.pump.flow_gain_m3_s_per_v + circuit.pump.input_dead_band_v)
    start_m = -sign * (circuit.actuator.stroke_m / 2 - stroke_margin_m)
    travel_m = sign * (position_m - start_m)
    if travel_m <= 0 or abs(position_m) >= circuit.actuator.stroke_m / 2 - stroke_margin_m:
        raise UserError(f"identify.operating_positions_m: {position_m:g} m must lie inside the travel "
                        f"±{circuit.actuator.stroke_m / 2 - stroke_margin_m:g} m (the stroke less stroke_margin_m)")
    params = parameter_vector(circuit, spec.load)
    y0 = initial_state(circuit, spec.load, InitialSpec(position_m=start_m))
    duration_s = 2.0 * travel_m / mean_speed_m_s + 2.0
    n_steps = int(round(duration_s / spec.step_s))
    states, _, _ = run_kernel(params, y0, np.full(n_steps + 1, command_v), spec.step_s, n_steps,
                              spec.record_every, spec.method, spec.rtol or 0.0)
    passed = np.flatnonzero(sign * (states[:, L.X] - position_m) >= 0)
    if passed.size == 0:
        raise UserError(f"identify: at {command_v:+.3g} V the piston did not reach x = {position_m:g} m in "
                        f"{duration_s:.3g} s (it stopped at {states[-1, L.X]:+.3g} m); the mean speed "
                        f"{mean_speed_m_s:g} m/s is not held")
    index = int(passed[0])
    window = states[max(0, index - int(round(STEADY_WINDOW_S * spec.solver.output_rate_hz))):index + 1, L.V]
    mean = float(np.mean(window))
    spread = float(np.max(np.abs(window - mean)) / abs(mean)) if mean != 0 else float("inf")
    return OperatingPoint(direction, states[index].copy(), command_v, params, position_m, spread)


def linearise(point: OperatingPoint) -> LinearisedPlant:
    """The Jacobian of the circuit's right-hand side at an operating point (central differences).

    Parameters
    ----------
    point : OperatingPoint

    Returns
    -------
    LinearisedPlant
    """
    y = point.state
    n = y.size
    dydt_plus, dydt_minus, aux = np.empty(n), np.empty(n), np.empty(L.N_AUX)

    def rhs_difference(y_plus, y_minus, u_plus, u_minus, step):
        circuit_rhs(y_plus, u_plus, point.parameters, dydt_plus, aux, False)
        circuit_rhs(y_minus, u_minus, point.parameters, dydt_minus, aux, False)
        return (dydt_plus - dydt_minus) / (2 * step)

    # The circuit's own states by TYPICAL_STATE, a dynamic valve's by the integrators' scales.
    own = L.N_STATES_CONFIG2 if point.parameters[L.CONFIGURATION] == 2 else L.N_STATES_CONFIG1
    typical = typical_state(point.parameters, n)
    typical[:own] = TYPICAL_STATE[:own]
    A = np.empty((n, n))
    for j in range(n):
        step = RELATIVE_STEP * max(abs(y[j]), typical[j])
        plus, minus = y.copy(), y.copy()
        plus[j] += step
        minus[j] -= step
        A[:, j] = rhs_difference(plus, minus, point.command_v, point.command_v, step)
    B = rhs_difference(y, y, point.command_v + COMMAND_STEP_V, point.command_v - COMMAND_STEP_V,
                       COMMAND_STEP_V)[:, None]
    C = np.zeros((1, n))
    C[0, L.V] = 1.0
    return LinearisedPlant(A, B, C, point)


