"""The records simulated at a parameter vector: the circuit with the fitted
(and tied) values, each record's own load, start and command, the simulated
channels at the record's sample times, and the weighted residuals.

The residuals compare the channels *band-limited* (``bandwidth_hz``): both the
measured and the simulated series pass the same zero-phase Butterworth
low-pass, and the residual keeps every ``k``-th sample, ``k`` the lag at which
filtered white noise decorrelates (so the kept residuals are close to white
again), each divided by the filter's noise gain (so ``s^2`` stays about 1 for
the noise levels given). Why: the circuit's valves limit-cycle at 30-90 Hz in
some lobes, and no model follows such a cycle's phase over dozens of periods;
sample by sample, a 1 % change of the oil's stiffness turns a matched cycle
into an unmatched one and the cost over the line volume or the bulk modulus
becomes a needle on a plateau. Below the cycle, its mean and envelope remain
and the cost is smooth.

A record that does not give ``initial_position_m`` starts at its first x
sample, which carries the sensor's noise; its x residual is then compared up to
a constant (its mean is removed, one degree of freedom), the least-squares
estimate of the start position's error. Past each excluded window x is compared
up to a new constant too: a limit cycle moves the piston by an amount no model
reproduces, and without it that shift would be fitted by the leakage and the
friction.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from hydrosize.circuits import layout as L
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.errors import SimulationDiverged, UserError
from hydrosize.sim.filters import butterworth_sos, sosfiltfilt
from hydrosize.simulation import run_kernel
from hydrosize.specs.params import full_path, with_values

__all__ = ["DECORRELATED", "DIVERGED_RESIDUAL", "FILTER_ORDER", "STATE_INDEX", "UNIFORM_SAMPLING",
           "band_limit", "BandLimit", "RecordModel", "simulate_task"]

# Where each channel sits in the simulated state.
STATE_INDEX = {"x": L.X, "v": L.V, "p_A": L.P_A, "p_B": L.P_B}
# Each residual of a simulation that diverged (weighted units): far above any
# fit, so the trust region shrinks away from it.
DIVERGED_RESIDUAL = 1e3
# Order of the Butterworth low-pass of the band-limited comparison (applied
# forwards and backwards, so its magnitude is squared and its phase zero).
FILTER_ORDER = 4
# Keep one residual in k, k the first lag where the filtered noise's
# autocorrelation falls below this.
DECORRELATED = 0.05
# Sampling intervals of a band-limited record may differ from their median by this fraction.
UNIFORM_SAMPLING = 0.01


@dataclass(frozen=True)
class BandLimit:
    """The band-limited comparison of one record's channels.

    Attributes
    ----------
    sos : ndarray or None
        Second-order sections of the low-pass (None: every sample compared as it is).
    keep : ndarray
        Indices of the samples compared.
    noise_gain : float
        Standard deviation of filtered unit white noise (1 without a filter).
    segment : ndarray of int
        Per compared sample, how many excluded windows lie before it (x is
        compared up to a constant in each segment past the first).
    """

    sos: Optional[np.ndarray]
    keep: np.ndarray
    noise_gain: float
    segment: np.ndarray

    def __call__(self, samples) -> np.ndarray:
        """The compared samples of a series, divided by the noise gain."""
        samples = np.asarray(samples, dtype=float)
        if self.sos is not None:
            samples = sosfiltfilt(self.sos, samples)
        return samples[self.keep] / self.noise_gain


def band_limit(record, bandwidth_hz) -> BandLimit:
    """The comparison of ``record`` at ``bandwidth_hz`` (None: every sample).

    Parameters
    ----------
    record : Record
        The record (its sample times and excluded windows are used).
    bandwidth_hz : float or None
        Cut-off of the zero-phase Butterworth low-pass, Hz; None: no filter, every sample
        outside the excluded windows compared.

    Raises
    ------
    UserError
        A bandwidth at or above the record's Nyquist frequency, or a record not
        uniformly sampled (naming the data row), which a filter needs.
    """
    n = record.t_s.size
    if bandwidth_hz is None:
        keep, segment = _outside(record, np.arange(n), 0.0)
        return BandLimit(None, keep, 1.0, segment)
    dt = np.diff(record.t_s)
    step = float(np.median(dt))
    uneven = np.abs(dt - step) > UNIFORM_SAMPLING * step
    if uneven.any():
        row = int(np.argmax(uneven)) + 2
        raise UserError(f"{record.source}: sampling interval {dt[row - 2]:g} s at data row {row} differs from "
                        f"the record's {step:g} s; a band-limited fit needs uniform sampling (resample the "
                        f"record, or set calibrate.bandwidth_hz: null to compare every sample)")
    nyquist = 0.5 / step
    if bandwidth_hz >= nyquist:
        raise UserError(f"{record.source}: calibrate.bandwidth_hz {bandwidth_hz:g} Hz is at or above the record's "
                        f"Nyquist frequency {nyquist:g} Hz; give a lower bandwidth or null")
    from scipy.signal import fftconvolve

    sos = butterworth_sos(FILTER_ORDER, bandwidth_hz, 2.0 * nyquist)
    # The impulse response has died out after this many samples; no lag beyond the record is used.
    span = min(int(np.ceil(20 * nyquist / bandwidth_hz)), n)
    impulse = np.zeros(2 * span + 1)
    impulse[span] = 1.0
    h = sosfiltfilt(sos, impulse)
    autocorrelation = fftconvolve(h, h[::-1])[h.size - 1:]  # O(n log n): a low bandwidth makes h long
    autocorrelation /= autocorrelation[0]
    k = max(1, int(np.argmax(np.abs(autocorrelation) < DECORRELATED)))
    keep, segment = _outside(record, np.arange(0, n, k), 2.0 / bandwidth_hz)
    return BandLimit(sos, keep, float(np.sqrt(h @ h)), segment)


def _outside(record, indices, widen_s: float) -> tuple:
    """The ``indices`` of samples outside the record's windows (:attr:`Record.windows_s`), each widened by
    ``widen_s``, and for each the number of windows before it.

    Raises
    ------
    UserError
        The windows leave fewer than two samples.
    """
    t = record.t_s[indices]
    windows = record.windows_s
    inside = np.zeros(t.size, dtype=bool)
    for start, end in windows:
        inside |= (t >= start - widen_s) & (t <= end + widen_s)
    if (~inside).sum() < 2:
        if not windows:
            raise UserError(f"{record.source}: too short for calibrate.bandwidth_hz: fewer than two samples "
                            f"remain one noise correlation time apart; give a higher bandwidth_hz, or null")
        raise UserError(f"{record.source}: the windows left out of the fit (exclude_s {record.exclude_s}, limit "
                        f"cycles found {record.cycles_s + record.model_cycles_s}) leave fewer than two samples of "
                        f"the record to compare")
    segment = np.array([sum(1 for start, _ in windows if start - widen_s <= time) for time in t[~inside]],
                       dtype=int)
    return indices[~inside], segment


def simulate_task(task):
    """Simulate one record (a worker's task); ``{channel: samples}`` or the divergence's message.

    ``task`` is ``(params, y0, u_grid, step_s, n_steps, method, rtol, t_s, channels)``.

    Parameters
    ----------
    task : tuple
        In that order: the kernel's parameter vector and initial state, the command on the
        step grid (V), the step (s) and the number of steps, the solver method and relative
        tolerance, the record's sample times (s) and the channels to return.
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
        Tied name -> the fitted name whose value it takes (names as the section writes them).
    executor
        From :func:`hydrosize.executors.make_executor`: the records (and the
        Jacobian's points) are simulated in one batch through it.
    bandwidth_hz : float, optional
        Compare the channels below this frequency (see the module); None: every sample.
    free_x_offset : sequence of bool, optional
        Per record: compare x up to a constant (the record starts at a noisy x sample).

    Raises
    ------
    UserError
        A record starts outside the stroke, or cannot be band-limited.
    """

    def __init__(self, spec, records, space, ties, executor, bandwidth_hz=None, free_x_offset=None):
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
        self.bandwidth_hz = bandwidth_hz
        self.free_x_offset = (list(free_x_offset) if free_x_offset is not None else [False] * len(records))
        self.refresh()

    def refresh(self):
        """Compare the records again after their windows changed (limit cycles found)."""
        self.bands = [band_limit(record, self.bandwidth_hz) for record in self.records]
        # The compared measurement, weighted, in the order of the residual vector.
        self._measured = [{channel: record.scales[channel] * band(record.measured[channel])
                           for channel in record.channels} for record, band in zip(self.records, self.bands)]
        self.size = sum(band.keep.size * len(record.channels) for record, band in zip(self.records, self.bands))

    def blocks(self, block_s: float) -> np.ndarray:
        """Per residual, its time block: the record and the ``block_s``-long stretch of it the sample
        lies in, every channel of a record at the same time in the same block (for the statistics'
        block-robust covariance, :func:`hydrosize.calibrate.fit.statistics`).

        Parameters
        ----------
        block_s : float
            Length of a block, s.
        """
        parts, first = [], 0
        for record, band in zip(self.records, self.bands):
            block = first + np.floor(record.t_s[band.keep] / block_s).astype(int)
            parts += [block] * len(record.channels)
            first = int(block.max()) + 1
        return np.concatenate(parts)

    def _x_segments(self, index) -> list:
        """The groups of record ``index``'s compared x samples that are each compared up to a constant."""
        record, band = self.records[index], self.bands[index]
        if "x" not in record.channels:
            return []
        first = 0 if self.free_x_offset[index] else 1
        return [np.flatnonzero(band.segment == k) for k in range(first, int(band.segment.max(initial=0)) + 1)
                if np.any(band.segment == k)]

    @property
    def offsets(self) -> int:
        """Constants removed from the residuals (x compared up to a constant per segment, see the module)."""
        return sum(len(self._x_segments(i)) for i in range(len(self.records)))

    def values_with_ties(self, x) -> dict:
        """The fitted values ``x`` (each parameter's unit) and the tied ones, by path.

        Parameters
        ----------
        x : array_like, shape (p,)
            Values of the fitted parameters (not the unit box), in the order of ``space.names``.
        """
        values = dict(zip(self.space.names, map(float, x)))
        values.update({tie: values[target] for tie, target in self.ties.items()})
        return values

    def spec_at(self, x):
        """The case with the fitted values ``x`` (and the tied ones) set.

        Parameters
        ----------
        x : array_like, shape (p,)
            Values of the fitted parameters (not the unit box), in the order of ``space.names``.
        """
        return with_values(self.spec, {full_path(name, self.spec): value
                                       for name, value in self.values_with_ties(x).items()})

    def circuit(self, x):
        """The circuit spec at ``x``.

        Parameters
        ----------
        x : array_like, shape (p,)
            Values of the fitted parameters (not the unit box), in the order of ``space.names``.
        """
        return self.spec_at(x).circuit

    def _tasks(self, z):
        spec = self.spec_at(self.space.from_unit(z))
        circuit = spec.circuit
        tasks = []
        for record, (u_grid, n_steps) in zip(self.records, self._grids):
            load = spec.load.model_copy(update={"attached_mass_kg": record.load_kg})
            initial = spec.initial.model_copy(update={"position_m": record.initial_position_m})
            tasks.append((parameter_vector(circuit, load), initial_state(circuit, load, initial), u_grid,
                          self.step_s, n_steps, spec.method, spec.rtol or 0.0, record.t_s, record.channels))
        return tasks

    def simulate_many(self, points) -> list:
        """Every record at each point of the unit box: a list (per point) of lists (per record) of
        ``{channel: samples}`` or a divergence's message.

        Parameters
        ----------
        points : array_like, shape (k, p) or (p,)
            Points in the unit box; one point may be given as a vector.
        """
        points = np.atleast_2d(points)
        tasks = [task for x in points for task in self._tasks(x)]
        outputs = self.executor.map(simulate_task, tasks)
        self.evaluations += len(points)
        self.simulations += len(tasks)
        n = len(self.records)
        return [outputs[i * n:(i + 1) * n] for i in range(len(points))]

    def residuals_of(self, outputs) -> np.ndarray:
        """Weighted residuals of one point's simulations (one item of :meth:`simulate_many`);
        a diverged simulation scores :data:`DIVERGED_RESIDUAL` on every residual.

        Parameters
        ----------
        outputs : list
            Per record, ``{channel: samples}`` at the record's sample times, or the message of a
            diverged simulation (str).
        """
        if any(isinstance(item, str) for item in outputs):
            return np.full(self.size, DIVERGED_RESIDUAL)
        parts = []
        for index, (item, record, band, measured) in enumerate(zip(outputs, self.records, self.bands,
                                                                   self._measured)):
            for channel in record.channels:
                r = record.scales[channel] * band(item[channel]) - measured[channel]
                if channel == "x":
                    for group in self._x_segments(index):
                        r[group] -= r[group].mean()
                parts.append(r)
        return np.concatenate(parts)

    def residuals_many(self, points) -> np.ndarray:
        """Weighted residuals at each point, shape (k, n) (see :meth:`residuals_of`).

        Parameters
        ----------
        points : array_like, shape (k, p) or (p,)
            Points in the unit box; one point may be given as a vector.
        """
        return np.array([self.residuals_of(outputs) for outputs in self.simulate_many(points)])
