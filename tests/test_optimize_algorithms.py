"""MNM, PSO and CMA-ES on standard test functions with known global minima, the
bound guarantee, determinism across workers, and interrupt/resume."""
import numpy as np
import pytest

from hydrosize.optimize import minimize
from hydrosize.optimize.mnm import box_vertices, initial_simplex, project_onto_vertices


# ----------------------------------------------------------------- test functions
def branin(x):
    b, c, t = 5.1 / (4 * np.pi ** 2), 5 / np.pi, 1 / (8 * np.pi)
    return (x[1] - b * x[0] ** 2 + c * x[0] - 6) ** 2 + 10 * (1 - t) * np.cos(x[0]) + 10


def goldstein_price(x):
    a, b = x
    return ((1 + (a + b + 1) ** 2 * (19 - 14 * a + 3 * a ** 2 - 14 * b + 6 * a * b + 3 * b ** 2))
            * (30 + (2 * a - 3 * b) ** 2 * (18 - 32 * a + 12 * a ** 2 + 48 * b - 36 * a * b + 27 * b ** 2)))


_H3_A = np.array([[3, 10, 30], [0.1, 10, 35], [3, 10, 30], [0.1, 10, 35]])
_H3_P = 1e-4 * np.array([[3689, 1170, 2673], [4699, 4387, 7470], [1091, 8732, 5547], [381, 5743, 8828]])
_H6_A = np.array([[10, 3, 17, 3.5, 1.7, 8], [0.05, 10, 17, 0.1, 8, 14],
                  [3, 3.5, 1.7, 10, 17, 8], [17, 8, 0.05, 10, 0.1, 14]])
_H6_P = 1e-4 * np.array([[1312, 1696, 5569, 124, 8283, 5886], [2329, 4135, 8307, 3736, 1004, 9991],
                         [2348, 1451, 3522, 2883, 3047, 6650], [4047, 8828, 8732, 5743, 1091, 381]])
_ALPHA = np.array([1.0, 1.2, 3.0, 3.2])


def hartmann3(x):
    return -float(_ALPHA @ np.exp(-np.sum(_H3_A * (x - _H3_P) ** 2, axis=1)))


def hartmann6(x):
    return -float(_ALPHA @ np.exp(-np.sum(_H6_A * (x - _H6_P) ** 2, axis=1)))


_SHEKEL_C = 0.1 * np.array([1, 2, 2, 4, 4, 6, 3, 7, 5, 5])
_SHEKEL_A = np.array([[4, 4, 4, 4], [1, 1, 1, 1], [8, 8, 8, 8], [6, 6, 6, 6], [3, 7, 3, 7],
                      [2, 9, 2, 9], [5, 5, 3, 3], [8, 1, 8, 1], [6, 2, 6, 2], [7, 3.6, 7, 3.6]], float)


def shekel10(x):
    return -float(np.sum(1.0 / (np.sum((x - _SHEKEL_A) ** 2, axis=1) + _SHEKEL_C)))


def rastrigin(x):
    return float(10 * x.size + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x)))


def rosenbrock(x):
    return float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))


# Boxes are shifted or skewed so no optimum sits at the centre (MNM's first vertex).
PROBLEMS = {
    "branin": (branin, [(-5, 10), (0, 15)], 0.397887357729739),
    "goldstein_price": (goldstein_price, [(-2, 1.5), (-2.5, 2)], 3.0),
    "hartmann3": (hartmann3, [(0, 1)] * 3, -3.86278214782076),
    "hartmann6": (hartmann6, [(0, 1)] * 6, -3.32236801141551),
    "shekel10": (shekel10, [(0, 9.5)] * 4, -10.5362837262196),
    "rastrigin2": (rastrigin, [(-4.2, 5.12), (-5.12, 3.9)], 0.0),
    "rosenbrock5": (rosenbrock, [(-2, 3)] * 5, 0.0),
}

# Evaluation budgets the methods must meet; MNM with the thesis's 15 restarts.
BUDGETS = {
    "mnm": {"branin": 3000, "goldstein_price": 3000, "hartmann3": 4000, "hartmann6": 12000,
            "shekel10": 8000, "rastrigin2": 3000, "rosenbrock5": 60000},
    "pso": {"branin": 20000, "goldstein_price": 20000, "hartmann3": 30000, "hartmann6": 60000,
            "shekel10": 60000, "rastrigin2": 20000, "rosenbrock5": 100000},
    "cmaes": {"branin": 5000, "goldstein_price": 5000, "hartmann3": 5000, "hartmann6": 20000,
              "shekel10": 30000, "rastrigin2": 10000, "rosenbrock5": 20000},
}
OPTIONS = {"mnm": {}, "pso": {"seed": 3}, "cmaes": {"seed": 3}}
LOCAL_OPTIONS = {"rosenbrock5": {"mnm": {"max_local_evals": 4000, "adaptive": True}}}


class BoxGuard:
    """The objective, failing the test if any evaluation leaves the box."""

    def __init__(self, fun, bounds):
        self.fun = fun
        self.lower, self.upper = np.array(bounds, float).T
        self.calls = 0

    def __call__(self, x):
        assert np.all(x >= self.lower) and np.all(x <= self.upper), f"evaluated outside the box: {x}"
        self.calls += 1
        return self.fun(x)


@pytest.mark.parametrize("name", PROBLEMS)
def test_no_box_has_its_optimum_at_the_centre(name):
    fun, bounds, f_star = PROBLEMS[name]
    centre = np.mean(np.array(bounds, float), axis=1)
    assert fun(centre) > f_star + 1e-2


@pytest.mark.parametrize("method", ["mnm", "pso", "cmaes"])
@pytest.mark.parametrize("name", PROBLEMS)
def test_reaches_the_global_minimum_within_budget_and_never_leaves_the_box(method, name):
    fun, bounds, f_star = PROBLEMS[name]
    guard = BoxGuard(fun, bounds)
    options = {**OPTIONS[method], **LOCAL_OPTIONS.get(name, {}).get(method, {})}
    result = minimize(guard, bounds, method=method, max_evals=BUDGETS[method][name], **options)
    assert result.fun - f_star < 1e-4, (result.fun, result.x, result.message)
    assert result.nfev <= BUDGETS[method][name]
    assert guard.calls <= result.nfev  # repeated points are computed once
    assert np.isclose(fun(result.x), result.fun)


def test_projection_follows_eqs_5_11_to_5_13_on_an_offset_box():
    lower, upper = np.array([1.0, -4.0, 10.0]), np.array([3.0, 0.0, 11.0])
    x0 = np.array([1.5, -1.0, 10.9])
    points = project_onto_vertices(x0, lower, upper)
    vertices = box_vertices(lower, upper)
    assert points.shape == (8, 3) and len({tuple(v) for v in vertices}) == 8
    # Translated to the origin: P^ = 0.5 V^ - 0.5 X0^ (eq. 5.12), translated back (5.13).
    d = 0.5 * (lower + upper)
    assert np.allclose(points, 0.5 * (vertices - d) - 0.5 * (x0 - d) + d)
    assert np.all(points >= lower) and np.all(points <= upper)


def test_simplexes_open_towards_the_centre_and_stay_in_the_box():
    lower, upper = np.zeros(3), np.array([1.0, 2.0, 4.0])
    first = initial_simplex(0.5 * (lower + upper), lower, upper, 4.0, first_run=True)
    assert np.allclose(np.diag(first[1:] - first[0]), [-0.25, 0.5, 1.0])  # eq. 5.10
    start = np.array([0.9, 0.2, 2.0])
    later = initial_simplex(start, lower, upper, 4.0, first_run=False)
    assert np.allclose(np.diag(later[1:] - later[0]), [-0.25, 0.5, 1.0])  # eq. 5.14
    corner = initial_simplex(upper, lower, upper, 1.0, first_run=False)
    assert np.all(corner >= lower) and np.all(corner <= upper)


def test_mnm_can_start_from_a_design_in_hand_and_improves_on_it():
    # A quadratic bowl whose minimum sits near the box's corner: from the centroid a 12-evaluation
    # budget cannot reach it, from a start beside it the first local run improves on the start.
    def bowl(x):
        return float(np.sum((np.asarray(x) - 0.9) ** 2))
    start = np.array([0.8, 0.85])
    from_start = minimize(bowl, [(-1, 1), (-1, 1)], method="mnm", max_evals=12, start=start)
    from_centre = minimize(bowl, [(-1, 1), (-1, 1)], method="mnm", max_evals=12)
    assert np.allclose(from_start.history_x[0], start) and np.allclose(from_centre.history_x[0], 0.0)
    assert from_start.fun < bowl(start) < from_centre.fun


def test_mnm_restarts_from_projections_not_already_used():
    result = minimize(shekel10, PROBLEMS["shekel10"][1], method="mnm")
    starts = [run.start for run in result.runs if run.kind == "nelder-mead"]
    assert len(starts) == 15
    assert len({tuple(s) for s in starts}) == len(starts)
    assert np.allclose(starts[0], 4.75)
    assert all(run.nfev == 16 for run in result.runs if run.kind == "projection")


def test_target_and_budget_stop_the_run():
    fun, bounds, _ = PROBLEMS["hartmann3"]
    stopped = minimize(fun, bounds, target=-3.8)
    assert stopped.success and stopped.fun <= -3.8 and "target" in stopped.message
    assert stopped.nfev < minimize(fun, bounds).nfev
    capped = minimize(fun, bounds, max_evals=57)
    assert capped.nfev == 57 and not capped.success and "budget" in capped.message


def test_vectorized_objective_gives_the_same_run():
    fun, bounds, _ = PROBLEMS["branin"]
    plain = minimize(fun, bounds, method="pso", seed=5, max_evals=3000)
    batched = minimize(lambda X: np.array([fun(x) for x in X]), bounds, method="pso", seed=5,
                       max_evals=3000, vectorized=True)
    assert np.array_equal(plain.history_x, batched.history_x)
    assert plain.fun == batched.fun


@pytest.mark.parametrize("method", ["mnm", "pso", "cmaes"])
def test_same_seed_same_result_with_one_or_two_workers(method):
    fun, bounds, _ = PROBLEMS["hartmann3"]
    kwargs = dict(method=method, seed=11, max_evals=2500)
    one = minimize(fun, bounds, workers=1, **kwargs)
    two = minimize(fun, bounds, workers=2, **kwargs)
    assert np.array_equal(one.x, two.x) and one.fun == two.fun and one.nfev == two.nfev
    assert np.array_equal(one.history_x, two.history_x)
    assert np.array_equal(one.history_f, two.history_f)


class InterruptAfter:
    """The objective, with Ctrl-C pressed during evaluation number ``calls``."""

    def __init__(self, fun, calls):
        self.fun, self.left = fun, calls

    def __call__(self, x):
        self.left -= 1
        if self.left < 0:
            raise KeyboardInterrupt
        return self.fun(x)


@pytest.mark.parametrize("method", ["mnm", "pso", "cmaes"])
def test_an_interrupted_and_resumed_run_ends_where_an_uninterrupted_one_does(method):
    fun, bounds, _ = PROBLEMS["shekel10"]
    kwargs = dict(method=method, seed=2, max_evals=4000)
    whole = minimize(fun, bounds, **kwargs)
    cut = minimize(InterruptAfter(fun, 777), bounds, **kwargs)
    assert cut.incomplete and cut.message == "interrupted" and cut.ncalls <= 777
    counted = InterruptAfter(fun, 10 ** 9)
    resumed = minimize(counted, bounds, resume=cut, **kwargs)
    assert not resumed.incomplete
    assert np.array_equal(resumed.x, whole.x) and resumed.fun == whole.fun
    assert resumed.nfev == whole.nfev
    assert np.array_equal(resumed.history_f, whole.history_f)
    assert resumed.ncalls == whole.ncalls - cut.ncalls  # nothing computed twice


@pytest.mark.parametrize("bounds, message", [
    ([(1, 0)], "must exceed lower"),
    ([(0, np.inf)], "finite"),
    ([1, 2], "pairs"),
])
def test_bad_bounds_are_refused(bounds, message):
    with pytest.raises(ValueError, match=message):
        minimize(rosenbrock, bounds)


def test_unknown_method_and_zero_budget_are_refused():
    with pytest.raises(ValueError, match="method must be one of"):
        minimize(rosenbrock, [(0, 1)] * 2, method="bfgs")
    with pytest.raises(ValueError, match="max_evals"):
        minimize(rosenbrock, [(0, 1)] * 2, max_evals=0)


def test_cmaes_seeds_are_its_own_distinct_seeds_give_distinct_runs_and_numpys_generator_is_untouched():
    kwargs = dict(method="cmaes", max_evals=300)
    np.random.seed(123)
    expected = np.random.random(3)
    np.random.seed(123)
    runs = {seed: minimize(hartmann3, [(0, 1)] * 3, seed=seed, **kwargs).history_f for seed in (3, -3, 4)}
    assert np.array_equal(np.random.random(3), expected)  # the caller's global stream carries on as if untouched
    assert not np.array_equal(runs[3], runs[-3]) and not np.array_equal(runs[3], runs[4])
    assert np.array_equal(minimize(hartmann3, [(0, 1)] * 3, seed=-3, **kwargs).history_f, runs[-3])


def test_an_objective_workers_cannot_take_is_refused_before_any_evaluation_and_leaves_no_worker():
    import multiprocessing

    calls = []

    def local(x):  # a function inside another: not picklable
        calls.append(x)
        return float(np.sum(x ** 2))

    for fun in (lambda x: float(np.sum(x ** 2)), local):
        with pytest.raises(ValueError, match="cannot be sent to worker processes .* define it at module level"):
            minimize(fun, [(-1, 1)] * 2, workers=2, max_evals=50)
    assert calls == [] and multiprocessing.active_children() == []
    # In this process the same objective is fine.
    assert minimize(local, [(-1, 1)] * 2, workers=1, max_evals=50).fun < 0.1


ORPHAN_SCRIPT = """
import sys, time
sys.path.insert(0, {folder!r})
from slow_objective import slow
from hydrosize.optimize import minimize
minimize(slow, [(-1, 1)] * 2, method="pso", seed=1, workers=2, max_evals=100000)
"""


def test_workers_die_with_a_parent_killed_outright(tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    (tmp_path / "slow_objective.py").write_text(
        "import time\nimport numpy as np\n\ndef slow(x):\n    time.sleep(0.05)\n    return float(np.sum(x ** 2))\n")
    script = tmp_path / "run.py"
    script.write_text(ORPHAN_SCRIPT.format(folder=str(tmp_path)))
    parent = subprocess.Popen([sys.executable, str(script)], env={**os.environ, "HYDROSIZE_MAX_WORKERS": "2"})

    def children():
        out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(parent.pid)], capture_output=True, text=True)
        return [int(pid) for pid in out.stdout.split()]

    deadline = time.time() + 60
    while len(children()) < 2 and time.time() < deadline:
        time.sleep(0.2)
    workers = children()
    assert len(workers) >= 2, "the pool did not start"
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    deadline = time.time() + 10
    alive = workers
    while alive and time.time() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in workers if os.path.exists(f"/proc/{pid}") and
                 "Z" not in open(f"/proc/{pid}/stat").read().split()[2]]
    for pid in alive:  # leave the machine clean even when the test fails
        os.kill(pid, signal.SIGKILL)
    assert alive == [], "workers outlived their parent"


def styblinski_tang(x):
    return float(0.5 * np.sum(x ** 4 - 16 * x ** 2 + 5 * x))


ST_MIN_4D = -39.16616570377142 * 4


def test_mnm_restarts_cover_the_box_once_they_revisit_a_minimum_and_the_seed_drives_them():
    # Styblinski-Tang's minima are mirror images: the thesis's projections cycle between two of them.
    box = [(-5, 5)] * 4
    thesis = [minimize(styblinski_tang, box, seed=s, max_evals=10_000, restarts="thesis") for s in (0, 1)]
    assert np.array_equal(thesis[0].history_f, thesis[1].history_f)  # deterministic: the seed plays no part
    assert thesis[0].fun > ST_MIN_4D + 10  # stuck at -142.53
    runs = [minimize(styblinski_tang, box, seed=s, max_evals=10_000) for s in (0, 1, 2)]
    for run in runs:
        assert run.fun < ST_MIN_4D + 1e-4 * abs(ST_MIN_4D)
        assert run.nfev == 10_000 and "budget" in run.message  # the search uses its whole budget
    assert not np.array_equal(runs[0].history_f, runs[1].history_f)


def michalewicz(x):
    i = np.arange(1, x.size + 1)
    return -float(np.sum(np.sin(x) * np.sin(i * x ** 2 / np.pi) ** 20))


@pytest.mark.parametrize("fun, box, f_star", [(rastrigin, [(-4.0, 5.12)] * 4, 0.0),
                                              (michalewicz, [(0.0, np.pi)] * 5, -4.687658179)],
                         ids=["rastrigin-4", "michalewicz-5"])
def test_mnm_line_restarts_solve_lattices_of_minima_that_uniform_restarts_miss(fun, box, f_star):
    # Issue 16: before the line restarts MNM solved Rastrigin-4 1/10 and Michalewicz-5 0/10 at
    # 10 000 evaluations (benchmarks/bench_global.py: now 8/10 and 9/10).
    runs = [minimize(fun, box, seed=s, max_evals=10_000) for s in (0, 1, 2)]
    solved = [r.fun - f_star <= 1e-4 * max(1.0, abs(f_star)) for r in runs]
    assert sum(solved) >= 2, [r.fun for r in runs]
    for r in runs:
        assert r.nfev == 10_000 and any(run.kind == "line" for run in r.runs)
        lines = [run for run in r.runs if run.kind == "line"]
        # A line batch varies one coordinate of the best minimum so far.
        batch = r.history_x[lines[0].first_eval:lines[0].first_eval + lines[0].nfev]
        assert batch.shape[0] == 16 and np.sum(np.ptp(batch, axis=0) > 0) == 1


def test_cmaes_starts_with_twice_the_default_population_and_restarts_until_the_budget():
    # Issue 16: with cma's default population (8 at n = 4) and 9 restarts Rastrigin-4 was solved
    # 3/10 at 10 000 evaluations; twice the population, restarting until the budget, 8/10.
    box = [(-4.0, 5.12)] * 4
    runs = [minimize(rastrigin, box, method="cmaes", seed=s, max_evals=10_000) for s in (0, 1, 2)]
    assert sum(r.fun <= 1e-4 for r in runs) >= 2, [r.fun for r in runs]
    assert all(r.nfev == 10_000 for r in runs)  # the budget is used
    batches = []
    minimize(rastrigin, box, method="cmaes", seed=0, max_evals=100, callback=lambda x, f, nfev: batches.append(nfev))
    assert batches[0] == 16  # the first generation: 2 (4 + floor(3 ln 4)) = 16


def test_pso_under_a_budget_ends_in_its_polish():
    result = minimize(hartmann3, [(0, 1)] * 3, method="pso", seed=4, max_evals=600)
    assert [run.kind for run in result.runs] == ["swarm", "polish"]
    assert result.runs[1].nfev > 0 and result.nfev == 600


def test_workers_are_capped_at_the_cores_unless_the_variable_says_otherwise(monkeypatch):
    from hydrosize.errors import UserError
    from hydrosize.executors import available_cores, make_executor, max_workers

    monkeypatch.delenv("HYDROSIZE_MAX_WORKERS", raising=False)
    assert max_workers() == available_cores()
    executor = make_executor(100_000)
    assert executor.workers == available_cores()  # not 100 000 processes
    executor.close()
    monkeypatch.setenv("HYDROSIZE_MAX_WORKERS", "3")
    executor = make_executor(8)
    assert executor.workers == 3
    executor.close()
    monkeypatch.setenv("HYDROSIZE_MAX_WORKERS", "lots")
    with pytest.raises(UserError, match="HYDROSIZE_MAX_WORKERS='lots': give a positive number"):
        make_executor(2)


def test_one_table_of_methods_on_each_side_of_the_spec_and_they_agree():
    from hydrosize.optimize.core import METHODS
    from hydrosize.specs.optimize import METHOD_OPTIONS, OptimizeSpec

    assert list(METHODS) == list(METHOD_OPTIONS)
    assert OptimizeSpec.model_fields["method"].annotation.__args__ == tuple(METHODS)
    for name, options in METHOD_OPTIONS.items():  # each method's options section is named after it
        assert OptimizeSpec.model_fields[name].annotation is options
