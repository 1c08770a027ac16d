"""The fixed-step integrators (RKC, TR-BDF2 and RK4): convergence as the step
halves, agreement with scipy's stiff reference solvers, and the plain-Python
path. Every test runs for every method."""
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from conftest import CONFIGS, make_spec, run
from hydrosize.circuits.parameters import initial_state, parameter_vector
from hydrosize.simulation import command_grid, simulate
from hydrosize.sim.integrate import rhs_at
from hydrosize.specs import load_case

SHIPPED = ["pocv_high_load", "pocv_low_load", "cbv_high_load", "cbv_low_load"]
METHODS = ["rkc", "trbdf2", "rk4"]


def _rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def _with_solver(spec, **solver):
    return spec.model_copy(update={"solver": spec.solver.model_copy(update=solver)})


def _with_step(spec, step_s):
    return _with_solver(spec, step_s=step_s)


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("name", SHIPPED)
def test_halving_the_default_step_changes_rms_velocity_by_less_than_0_1_percent(name, method):
    spec = _with_solver(load_case(CONFIGS / f"{name}.yaml").spec, method=method)
    coarse = simulate(spec)
    fine = simulate(_with_step(spec, spec.step_s / 2))
    assert abs(_rms(coarse.v) / _rms(fine.v) - 1) < 1e-3


def reference_solution(spec, t_out):
    """The same right-hand side and command, by LSODA at tight tolerances."""
    params = parameter_vector(spec.circuit, spec.load)
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, _ = command_grid(spec.signal, spec.step_s)
    atol = np.array([1e-9, 1e-9, 1.0, 1.0, 1e-12, 1.0, 1.0])[: y0.size]
    sol = solve_ivp(lambda t, y: rhs_at(t, y, params, u_grid, spec.step_s), (0.0, t_out[-1]), y0,
                    method="LSODA", rtol=1e-9, atol=atol, t_eval=t_out, max_step=5e-3)
    assert sol.success, sol.message
    return sol.y


STEP = {"kind": "step", "amplitude_v": 2.0, "start_s": 0.05}
CHIRP = {"kind": "chirp", "amplitude_v": 2.0, "omega_min_rad_s": 2.0, "omega_max_rad_s": 25.0,
         "fade_in_fraction": 0.1, "fade_out_fraction": 0.1}


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("configuration", [1, 2])
@pytest.mark.parametrize("signal", [STEP, CHIRP], ids=["step", "chirp"])
def test_integrator_agrees_with_lsoda_within_1_percent_rms_velocity(configuration, signal, method):
    spec = make_spec(configuration, 245.0, signal={**signal, "duration_s": 3.0}, solver={"method": method})
    r = simulate(spec)
    y = reference_solution(spec, r.t)
    assert abs(_rms(r.v) / _rms(y[1]) - 1) < 0.01
    assert _rms(r.v - y[1]) < 0.01 * _rms(y[1])


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("configuration", [1, 2])
@pytest.mark.parametrize("signal", [STEP, CHIRP], ids=["step", "chirp"])
def test_plain_python_and_jitted_kernels_agree_with_lsoda(configuration, signal, backend, method, tmp_path):
    # A short run, so the plain-Python path (NUMBA_DISABLE_JIT=1) stays quick.
    spec = make_spec(configuration, 245.0, signal={**signal, "duration_s": 0.3}, solver={"method": method})
    r = run(spec, backend, tmp_path)
    y = reference_solution(spec, r.t)
    assert _rms(r.v - y[1]) < 0.01 * _rms(y[1])
    # Pointwise, 0.5 % + 1 kPa: the second-order methods' error peaks where
    # POCV_A closes (t = 0.27 s on the step), an event that amplifies earlier
    # local errors; a pressure transducer's +-0.25 % of 25 MPa is ten times this.
    assert np.allclose(r.p_A, y[2], rtol=5e-3, atol=1e3)


@pytest.mark.parametrize("method", METHODS)
def test_plain_python_reproduces_the_jitted_run(method, tmp_path):
    spec = make_spec(2, 41.0, signal={**CHIRP, "duration_s": 0.2}, solver={"method": method})
    jitted = run(spec, "jit")
    plain = run(spec, "python", tmp_path)
    for name in ("x", "v", "p_A", "p_B", "p_a", "p_b", "jerk"):
        assert np.allclose(getattr(plain, name), getattr(jitted, name), rtol=1e-9, atol=1e-9), name


@pytest.mark.parametrize("method, reason", [("trbdf2", "Newton"), ("rk4", "is not finite"), ("rkc", "is not finite")])
def test_a_failed_run_reports_when_and_in_which_state(method, reason):
    from hydrosize.circuits import layout as L
    from hydrosize.errors import SimulationDiverged
    from hydrosize.simulation import run_kernel
    spec = make_spec(1, 245.0, signal={**STEP, "duration_s": 0.01})
    params = parameter_vector(spec.circuit, spec.load)
    params[L.FRICTION_VISCOUS] = np.nan            # poisons the right-hand side from the start
    y0 = initial_state(spec.circuit, spec.load, spec.initial)
    u_grid, n_steps = command_grid(spec.signal, spec.step_s)
    with pytest.raises(SimulationDiverged) as failure:
        run_kernel(params, y0, u_grid, 1e-3, 10, 1, method, 1e-5)
    assert failure.value.time_s == pytest.approx(1e-3)
    assert failure.value.state in ("x", "v", "p_A", "p_B", "Q_pump")
    assert reason in str(failure.value)


@pytest.mark.parametrize("method", ["rkc", "trbdf2"])
def test_a_command_jump_between_steps_is_seen_by_the_next_step(method):
    # The closed loop holds its command over a sample (ZOH); the derivative a
    # substepping method carries from the last step must not lag the jump.
    from hydrosize.circuits import layout as L
    from hydrosize.sim.integrate import METHODS as CODES, step_once, workspace
    spec = make_spec(1, 245.0)
    params = parameter_vector(spec.circuit, spec.load)
    y_start = initial_state(spec.circuit, spec.load, spec.initial)
    code = CODES[method]
    carried = y_start.copy()
    work = workspace(carried, 0.0, params, code, 1e-6)
    assert step_once(carried, 1e-3, 0.0, 0.0, 0.0, params, code, work)
    before_jump = carried.copy()
    assert step_once(carried, 1e-3, 2.0, 2.0, 2.0, params, code, work)
    fresh = before_jump.copy()
    assert step_once(fresh, 1e-3, 2.0, 2.0, 2.0, params, code, workspace(fresh, 2.0, params, code, 1e-6))
    np.testing.assert_allclose(carried, fresh, rtol=1e-6, atol=1e-9)
    # The pump flow rose within the step, by about k_pmp u dt / tau_p.
    rise = params[L.PUMP_GAIN] * 2.0 * 1e-3 * params[L.INV_PUMP_TAU]
    assert carried[4] > before_jump[4] + 0.5 * rise


@pytest.mark.parametrize("name", ["pocv_high_load", "cbv_high_load"])
def test_derived_parameters_follow_in_place_edits_through_derive_constants(name):
    # The right-hand side reads 1/tau_p, 1/m, sqrt(2/rho), ... from the vector:
    # an edited primary entry takes effect once derive_constants has run.
    from hydrosize.circuits import layout as L
    from hydrosize.circuits.parameters import derive_constants
    spec = load_case(CONFIGS / f"{name}.yaml").spec
    params = parameter_vector(spec.circuit, spec.load)
    assert np.array_equal(derive_constants(params.copy()), params)
    params[L.PUMP_TAU], params[L.DENSITY], params[L.MASS] = 0.05, 900.0, 400.0
    derive_constants(params)
    assert params[L.INV_PUMP_TAU] == 1.0 / 0.05 and params[L.INV_MASS] == 1.0 / 400.0
    assert params[L.SQRT_2_OVER_DENSITY] == np.sqrt(2.0 / 900.0)


def test_newton_matrix_inverse_pivots_and_reports_a_singular_matrix():
    # TR-BDF2 keeps (I - d h J)^-1 explicitly (Gauss-Jordan with partial
    # pivoting). States relaxing at exactly 1 / (d h) zero the diagonal of
    # I - d h J, so the inverse needs the pivoting; a zero column (one such
    # state that nothing depends on) has no inverse.
    from hydrosize.sim import implicit
    rng = np.random.default_rng(3)
    n = 7
    mats = np.zeros((implicit.N_MATS, n, n))
    ctl = np.zeros(implicit.N_CTL)
    h, level = 0.5, 2              # a step at which d h / (d h) rounds to exactly 1
    jacobian = rng.normal(size=(n, n)) / (implicit.D * h)
    np.fill_diagonal(jacobian, 1.0 / (implicit.D * h))
    mats[implicit.JAC] = jacobian
    assert np.all(np.diag(np.eye(n) - implicit.D * h * jacobian) == 0.0)
    assert implicit._invert(h, level, mats, ctl)
    newton_matrix = np.eye(n) - implicit.D * h * jacobian
    np.testing.assert_allclose(mats[implicit.INVERSE + level] @ newton_matrix, np.eye(n), atol=1e-10)
    assert ctl[implicit.C_SLOT_H + level] == h
    jacobian[:, 3] = 0.0
    jacobian[3, 3] = 1.0 / (implicit.D * h)
    mats[implicit.JAC] = jacobian
    assert 1.0 - implicit.D * h * jacobian[3, 3] == 0.0
    assert not implicit._invert(h, level, mats, ctl)
    assert ctl[implicit.C_SLOT_H + level] == 0.0


def test_trbdf2_takes_quiet_steps_whole_and_recording_less_often_does_not_perturb_the_run():
    # Configuration 2 holding a steady extension: once settled, TR-BDF2
    # takes each 1 ms step whole (about two right-hand sides, no substeps),
    # and recording at 1 kHz or 500 Hz integrates the same trajectory.
    from hydrosize.sim.integrate import METHODS as CODES, integrate
    def run(duration_s, record_every):
        spec = make_spec(2, 245.0, signal={"kind": "step", "amplitude_v": 1.0, "start_s": 0.05,
                                           "duration_s": duration_s}, solver={"method": "trbdf2"})
        params = parameter_vector(spec.circuit, spec.load)
        y0 = initial_state(spec.circuit, spec.load, spec.initial)
        u_grid, n_steps = command_grid(spec.signal, spec.step_s)
        out = integrate(y0, params, u_grid, spec.step_s, n_steps, record_every, CODES["trbdf2"], spec.rtol)
        assert out[0] == 0
        return out[6][:out[1]], out[9][0]
    states_6s, work_6s = run(6.0, 1)
    _, work_3s = run(3.0, 1)
    assert (work_6s - work_3s) / 3000.0 < 2.2      # right-hand sides per ms over the last 3 s (2.08)
    states_500hz, _ = run(6.0, 2)
    np.testing.assert_array_equal(states_500hz, states_6s[::2])


def test_an_edited_kernel_source_drops_numbas_cache(tmp_path):
    # numba keys its cache on a function's own file: an integrator would otherwise keep
    # machine code that reads an edited layout's old indices.
    import shutil

    import hydrosize

    root = Path(hydrosize.__file__).parent
    for name in hydrosize._KERNEL_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(root / name, tmp_path / name)
    cached = tmp_path / "sim" / "__pycache__" / "integrate.run-1.py311.nbi"
    cached.parent.mkdir()
    cached.write_bytes(b"old")
    hydrosize._drop_stale_kernel_cache(tmp_path)  # no record of the sources: drop
    assert not cached.exists()
    cached.write_bytes(b"new")
    hydrosize._drop_stale_kernel_cache(tmp_path)  # unchanged sources: keep
    assert cached.exists()
    with open(tmp_path / "circuits" / "layout.py", "a") as f:
        f.write("N_PARAMS = 73\n")
    hydrosize._drop_stale_kernel_cache(tmp_path)
    assert not cached.exists()
