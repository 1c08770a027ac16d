"""The numba kernels run in chunks (so an interrupt is acted on between them,
never inside compiled code) and the chunks change nothing: every method's run
in chunks of any size is the one-call run bit for bit, states, outputs, work
counters and adaptive state alike; a diverging run fails at the same step; a
pending Ctrl-C or SIGTERM stops a run between chunks, or not at all while a
stage stops softly; a second one ends the command at once."""
import os
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest

from conftest import CONFIGS
from hydrosize import interrupts
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.closedloop.kernel import closed_loop
from hydrosize.closedloop.run import run_loop, sampled_controller
from hydrosize.errors import SimulationDiverged
from hydrosize.sim.implicit import C_N_REJECTED, C_N_RHS
from hydrosize.sim.integrate import METHODS, POS_ROW, POS_STEP, POS_UNTIL_RECORD, advance_run, integrate, start_run
from hydrosize.simulation import command_grid, run_kernel
from hydrosize.specs import CaseSpec, load_case

# Out, back through the centre and home: both directions, valve events, quiet holds, 1.8 s.
SHORT_SIGNAL = {"kind": "multistep", "levels": [0, 1, -1, 0], "hold_s": 0.3, "ramp_s": 0.2}
# Chunk sizes in steps: one step, odd sizes, one large.
CHUNK_SIZES = [1, 7, 333, 100_000]


def _short(name, method, **solver):
    spec = load_case(CONFIGS / f"{name}.yaml").spec
    data = spec.model_dump(mode="json")
    data["signal"] = SHORT_SIGNAL
    data["solver"].update({"method": method, "step_s": None, "rtol": None, **solver})
    return CaseSpec.model_validate(data)


def _kernel_arguments(spec):
    """``integrate``'s arguments for a spec."""
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s)
    return y0, params, u_grid, spec.step_s, n_steps, spec.record_every, METHODS[spec.method], spec.rtol or 0.0


def _in_chunks(y0, params, u_grid, step_s, n_steps, record_every, method, rtol, size):
    """The run in chunks of ``size`` steps: the records, the final state and the workspace."""
    y, last, work, states, aux, u, position = start_run(y0, params, u_grid, n_steps, record_every, method, rtol)
    while position[POS_STEP] < n_steps:
        end = min(n_steps, position[POS_STEP] + size)
        status, _, _ = advance_run(y, last, params, u_grid, step_s, n_steps, record_every, method, work, states,
                                   aux, u, position, end)
        assert status == 0 and position[POS_STEP] == end
    rows = position[POS_ROW]
    return states[:rows], aux[:rows], u[:rows], y, work


@pytest.mark.parametrize("name", ["pocv_high_load", "cbv_high_load"])
@pytest.mark.parametrize("method", list(METHODS))
def test_a_run_in_chunks_of_any_size_is_the_one_call_run_bit_for_bit(name, method):
    arguments = _kernel_arguments(_short(name, method))
    status, rows, _, _, _, final, states, aux, u, counts = integrate(*arguments)
    assert status == 0 and rows == arguments[4] // arguments[5] + 1
    reference = _in_chunks(*arguments, 10 ** 9)[4]
    for size in CHUNK_SIZES:
        got_states, got_aux, got_u, got_final, work = _in_chunks(*arguments, size)
        assert np.array_equal(got_states, states[:rows]), (method, size)
        assert np.array_equal(got_aux, aux[:rows]) and np.array_equal(got_u, u[:rows]), (method, size)
        assert np.array_equal(got_final, final), (method, size)
        # The carried adaptive state and the work done: the same too (substep level, Newton's
        # rate, the last error estimate, the Jacobian and inverses, every counter).
        ctl, vec, mats = work[8], work[6], work[7]
        assert np.array_equal(ctl[C_N_RHS:C_N_REJECTED + 1], counts), (method, size)
        assert np.array_equal(ctl, reference[8]) and np.array_equal(vec, reference[6])
        assert np.array_equal(mats, reference[7])
    # The production path, whose chunks follow the wall clock: the same arrays.
    for first, target in ((5, None), (64, 1e-4), (1024, 0.1)):
        y0, params, u_grid, step_s, n_steps, every, _, rtol = arguments
        got = run_kernel(params, y0, u_grid, step_s, n_steps, every, method, rtol,
                         first_chunk_steps=first, chunk_target_s=target)
        assert all(np.array_equal(a, b) for a, b in zip(got, (states[:rows], aux[:rows], u[:rows])))


@pytest.mark.parametrize("method", list(METHODS))
def test_a_run_told_its_command_a_step_at_a_time_is_the_one_call_run_bit_for_bit(method):
    # What a co-simulation does (hydrosize.fmu): each call sees only the command up to the end
    # of the steps it takes, on a grid of its own.
    y0, params, u_grid, step_s, n_steps, every, code, rtol = _kernel_arguments(_short("cbv_high_load", method))
    status, rows, _, _, _, final, states, *_ = integrate(y0, params, u_grid, step_s, n_steps, 1, code, rtol)
    assert status == 0
    y, last, work, got, aux, u, position = start_run(y0, params, u_grid[:2].copy(), 1, 1, code, rtol)
    for k in range(n_steps):
        position[POS_ROW], position[POS_UNTIL_RECORD], position[POS_STEP] = 1, 1, 0
        status, _, _ = advance_run(y, last, params, u_grid[k:k + 2].copy(), step_s, 1, 1, code, work, got, aux, u,
                                   position, 1)
        assert status == 0
        assert np.array_equal(got[1], states[k + 1]), (method, k)
    assert np.array_equal(y, final)


@pytest.mark.parametrize("size", [1, 13])
def test_a_diverging_run_in_chunks_fails_at_the_same_step_in_the_same_state(size):
    spec = CaseSpec.model_validate({"circuit": {"configuration": 2, "lines": {"volume_a_m3": 1.3e-4,
                                                                               "volume_b_m3": 1.3e-4}},
                                    "solver": {"method": "rk4", "step_s": 1.0e-3}})
    y0, params, u_grid, step_s, n_steps, every, method, rtol = _kernel_arguments(spec)
    status, rows, bad, t_fail, last, failed, *_ = integrate(y0, params, u_grid, step_s, n_steps, every, method, rtol)
    assert status != 0
    with pytest.raises(SimulationDiverged) as raised:
        run_kernel(params, y0, u_grid, step_s, n_steps, every, "rk4", rtol, first_chunk_steps=size,
                   chunk_target_s=None)
    error = raised.value
    assert error.time_s == t_fail and error.value == failed[bad]
    assert list(error.last_state.values()) == list(last)


def _loop_arguments(method, configuration):
    spec = CaseSpec.model_validate({"circuit": {"configuration": configuration}, "solver": {"method": method},
                                    "closed_loop": {"controller": {"gain": 300, "zeros_rad_s": [10], "integrators": 1},
                                                    "loads_kg": [245], "references_m_s": [0.03], "duration_s": 0.5}})
    section = spec.closed_loop
    sampled = sampled_controller(section)
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    t = np.arange(int(round(section.duration_s * section.sample_rate_hz)) + 1) / section.sample_rate_hz
    reference = np.where(t >= section.step_time_s, 0.03, 0.0)
    steps_per_sample = int(round(1.0 / section.sample_rate_hz / spec.step_s))
    return (y0, params, reference, sampled.controller_discrete.sos, sampled.prefilter_discrete.sos, spec.step_s,
            steps_per_sample, section.saturation_v, spec.circuit.pump.input_dead_band_v, section.anti_windup,
            METHODS[method], spec.rtol or 0.0, sampled.controller_discrete.sos, sampled.prefilter_discrete.sos, False)


@pytest.mark.parametrize("configuration", [1, 2])
@pytest.mark.parametrize("method", list(METHODS))
def test_the_closed_loop_in_chunks_is_the_one_call_loop_bit_for_bit(method, configuration):
    arguments = _loop_arguments(method, configuration)
    _chunks_match(arguments, method)


@pytest.mark.parametrize("method", list(METHODS))
def test_a_loop_scheduled_by_direction_in_chunks_is_the_one_call_loop_bit_for_bit(method):
    # The pair in force and the switch are carried across chunk boundaries too.
    arguments = list(_loop_arguments(method, 2))
    t = np.arange(arguments[2].size) / 1000.0
    arguments[2] = np.where(t >= 0.25, -0.03, np.where(t >= 0.05, 0.03, 0.0))  # a reversal
    retraction = arguments[3].copy()
    retraction[0, :3] *= 2.0  # twice the gain
    arguments[12], arguments[14] = retraction, True
    whole = closed_loop(*arguments)
    assert np.any(whole[9] == 1) and np.any(whole[9][:200] == 0)
    _chunks_match(tuple(arguments), method)


def _chunks_match(arguments, method):
    whole = closed_loop(*arguments)
    assert whole[0] == 0 and whole[1] == arguments[2].size
    for first, target in ((1, None), (37, None), (64, 1e-4)):
        got = run_loop(*arguments, first_chunk_samples=first, chunk_target_s=target)
        assert got[:3] == whole[:3], (method, first)
        assert all(np.array_equal(a, b) for a, b in zip(got[3:], whole[3:])), (method, first)


def _long_run():
    # Configuration 2 by RK4 at 10 us over the shipped 19 s command: about 0.7 s of kernel.
    spec = _short("cbv_high_load", "rk4", step_s=1.0e-5)
    spec = spec.model_copy(update={"signal": load_case(CONFIGS / "cbv_high_load.yaml").spec.signal})
    y0, params, u_grid, step_s, n_steps, every, _, rtol = _kernel_arguments(spec)
    return lambda: run_kernel(params, y0, u_grid, step_s, n_steps, every, "rk4", rtol)


@contextmanager
def _signal_soon(number, delay_s=0.05):
    """Send this process ``number`` after ``delay_s``; the block waits for it to be sent
    (inside ``interrupts.command()``, whose handler must still be there to receive it)."""
    timer = threading.Timer(delay_s, os.kill, (os.getpid(), number))
    timer.start()
    try:
        yield
    finally:
        timer.join()


def test_a_signal_during_a_run_is_acted_on_between_chunks():
    run = _long_run()
    run()  # compiled and timed
    started = time.perf_counter()
    whole = run()
    whole_s = time.perf_counter() - started
    with interrupts.command():
        with _signal_soon(signal.SIGTERM), pytest.raises(interrupts.Interrupted) as raised:
            started = time.perf_counter()
            run()
        stopped_s = time.perf_counter() - started
    assert raised.value.signum == signal.SIGTERM and raised.value.exit_code == 143
    assert stopped_s < 0.5 * whole_s, (stopped_s, whole_s)
    # A stage that stops softly finishes the run in hand, and it is the uninterrupted run.
    with interrupts.command(), interrupts.deferred():
        with _signal_soon(signal.SIGINT):
            result = run()
        assert interrupts.received() == [signal.SIGINT]
    assert all(np.array_equal(a, b) for a, b in zip(result, whole))
    # Without the command's handler, nothing is asked of a library call.
    interrupts.check()


SECOND_SIGNAL = """
import os, signal, sys, time
from hydrosize import interrupts
interrupts.install()
os.kill(os.getpid(), signal.SIGTERM)
time.sleep(0.01)
assert interrupts.received() == [signal.SIGTERM]
with interrupts.held():
    os.kill(os.getpid(), signal.SIGINT)   # during a write: held
    time.sleep(0.01)
print("held", flush=True)
os.kill(os.getpid(), signal.SIGINT)       # a second signal outside a write: at once
time.sleep(5)
print("not reached")
"""


def test_a_second_signal_ends_the_process_at_once_except_during_a_write():
    done = subprocess.run([sys.executable, "-c", SECOND_SIGNAL], capture_output=True, text=True, timeout=60)
    assert done.returncode == 130, done.stderr
    assert done.stdout.split() == ["held"]
    assert done.stderr.strip().splitlines() == ["stopped at once by a second SIGINT; nothing more was written"]
