"""The records simulated at a parameter vector: the circuit with the fitted
(and tied) values, each record's own load, start and command, the simulated
channels at the record's sample times, and the weighted residuals."""
from __future__ import annotations

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.errors import SimulationDiverged, UserError
from hydrosize.simulation import run_kernel
from hydrosize.specs.circuit import circuit_with_values

# Where each channel sits in the simulated state.
STATE_INDEX = {"x": L.X, "v": L.V, "p_A": L.P_A, "p_B": L.P_B}
# Each residual of a simulation that diverged (weighted units): far above any
# fit, so the trust region shrinks away from it.
DIVERGED_RESIDUAL = 1e3


def simulate_task(task):
    """Simulate one record (a worker's task); ``{channel: samples}`` or the divergence's message.

    ``task`` is ``(params, y0, u_grid, step_s, n_steps, method, rtol, t_s, channels)``.
    """
    params, y0, u_grid, step_s, n_steps, method, rtol, t_s, channels = task
    try:
        states, _, _ = run_kernel(params, y0, u_grid, step_s, n_steps, 1, method, rtol)
    except SimulationDiverged as error:
        return str(error)
    grid = np.arange(states.shape[0]) * step_s
    return {channel: np.interp(t_s, grid, states[:, STATE_INDEX[channel]]) for channel in channels}


class RecordModel:
    """The weighted residuals of every record as a function of the fitted parameters.

    Parameters
    ----------
    spec : CaseSpec
        The case: its circuit, load law, solver.
    records : list of Record
        The records (see :mod:`hydrosize.calibrate.records`).
    space : FitSpace
        The fitted parameters and their unit box: every point this model takes is in it.
    ties : dict
        Tied path -> the fitted path whose value it takes.
    executor
        From :func:`hydrosize.executors.make_executor`: the records (and the
        Jacobian's points) are simulated in one batch through it.

    Raises
    ------
    UserError
        A record starts outside the stroke.
    """

    def __init__(self, spec, records, space, ties, executor):
        self.spec, self.records, self.space, self.ties = spec, records, space, dict(ties)
        self.executor = executor
        self.step_s = spec.step_s
        self.evaluations = 0
        self.simulations = 0
        half = 0.5 * spec.circuit.actuator.stroke_m
        self._grids = []
        for record in records:
            if abs(record.initial_position_m) > half:
                raise UserError(f"{record.source}: the record starts at x = {record.initial_position_m:g} m, "
                                f"outside the stroke (|x| <= {half:g} m)")
            n_steps = max(1, int(np.ceil(record.t_s[-1] / self.step_s - 1e-9)))
            # The command on the step grid, linearly interpolated as a CSV signal is.
            self._grids.append((np.interp(np.arange(n_steps + 1) * self.step_s, record.t_s, record.u_v), n_steps))
        self.weights = np.concatenate([np.full(record.t_s.size, record.scales[channel])
                                       for record in records for channel in record.channels])
        self.measured = np.concatenate([record.measured[channel] for record in records
                                        for channel in record.channels])

    @property
    def size(self) -> int:
        """Residuals in all."""
        return self.measured.size

    def values_with_ties(self, x) -> dict:
        """The fitted values ``x`` (each parameter's unit) and the tied ones, by path."""
        values = dict(zip(self.space.names, map(float, x)))
        values.update({tie: values[target] for tie, target in self.ties.items()})
        return values

    def circuit(self, x):
        """The circuit spec at ``x``."""
        return circuit_with_values(self.spec.circuit, self.values_with_ties(x))

    def _tasks(self, z):
        circuit = self.circuit(self.space.from_unit(z))
        spec = self.spec
        tasks = []
        for record, (u_grid, n_steps) in zip(self.records, self._grids):
            load = spec.load.model_copy(update={"attached_mass_kg": record.load_kg})
            initial = spec.initial.model_copy(update={"position_m": record.initial_position_m})
            tasks.append((parameter_vector(circuit, load), initial_state(circuit, load, initial), u_grid,
                          self.step_s, n_steps, spec.method, spec.rtol or 0.0, record.t_s, record.channels))
        return tasks

    def simulate_many(self, points) -> list:
        """Every record at each point of the unit box: a list (per point) of lists (per record) of
        ``{channel: samples}`` or a divergence's message."""
        points = np.atleast_2d(points)
        tasks = [task for x in points for task in self._tasks(x)]
        outputs = self.executor.map(simulate_task, tasks)
        self.evaluations += len(points)
        self.simulations += len(tasks)
        n = len(self.records)
        return [outputs[i * n:(i + 1) * n] for i in range(len(points))]

    def residuals_of(self, outputs) -> np.ndarray:
        """Weighted residuals of one point's simulations (one item of :meth:`simulate_many`);
        a diverged simulation scores :data:`DIVERGED_RESIDUAL` on every residual."""
        if any(isinstance(item, str) for item in outputs):
            return np.full(self.size, DIVERGED_RESIDUAL)
        simulated = np.concatenate([item[channel] for item, record in zip(outputs, self.records)
                                    for channel in record.channels])
        return self.weights * (simulated - self.measured)

    def residuals_many(self, points) -> np.ndarray:
        """Weighted residuals at each point, shape (k, n) (see :meth:`residuals_of`)."""
        return np.array([self.residuals_of(outputs) for outputs in self.simulate_many(points)])
