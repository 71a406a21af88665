"""Exact switching times: the arcs of a mesh solution, their own sub-meshes, and the
switching-time NLP's answer against an independent integrator and against itself on finer
sub-meshes and the other collocation scheme."""

import numpy as np
import pytest

from models.dynamics import angular_energy
from models.reference import simulate_piecewise_constant
from ocp.arcs import (
    Arc,
    SwitchingTimes,
    _runs,
    arcs_from_control,
    merge_arcs,
    solve_switching_times,
    switching_grid,
)
from ocp.collocation import Transcription
from ocp.declaration import declare
from ocp.guess import phase_locked_guess, simulated_guess
from ocp.problem import Collocation, Horizon, Pendulum, Problem

SHORT = Problem(Pendulum(length=3.0, theta=0.2), horizon=Horizon(duration=10.0))
"""Ten seconds of a 3-m pendulum (about three swings): quick, one structure."""


@pytest.fixture(scope="module")
def mesh_solution():
    dec = declare(SHORT)
    tr = Transcription(dec, Collocation(intervals=100))
    run = tr.solve(simulated_guess(tr, phase_locked_guess(SHORT, 100, 0.75)))
    assert run.success
    return dec, tr.unpack(run.w), run


def _resimulated_gain(problem, t, u):
    traj = simulate_piecewise_constant(t, u, problem.pendulum.initial_state, rtol=1e-12,
                                       atol=1e-12)
    return angular_energy(traj.theta[-1], traj.omega[-1], traj.r[-1]) / \
        problem.pendulum.initial_energy, traj


def test_runs_at_the_bounds_merge_and_a_switch_inside_an_interval_keeps_the_travel():
    t = np.arange(7.0)
    u = np.array([-0.4, -0.4, 0.2, 0.8, 0.8, 0.8])  # the switch falls inside [2, 3)
    arcs = arcs_from_control(t, u, (-0.4, 0.8), coast=False)
    assert [a.u for a in arcs] == [-0.4, 0.8]
    # travel on [2, 3): 0.2 = -0.4 s + 0.8 (1 - s)  =>  s = 0.5
    assert arcs[0].end == pytest.approx(2.5) and arcs[1].duration == pytest.approx(3.5)
    travel = sum(a.u * a.duration for a in arcs)
    assert travel == pytest.approx(np.sum(u))


@pytest.mark.parametrize("seed", range(4))
def test_the_speed_runs_on_arrays_are_the_merged_list_of_arcs(seed):
    """``_runs`` (arrays, for a play-out's tens of thousands of steps) against the list of
    one arc per interval merged by ``merge_arcs``: the same arcs, to the last bit."""
    rng = np.random.default_rng(seed)
    for _ in range(50):
        n = int(rng.integers(1, 300))
        t = np.cumsum(np.concatenate([[3 * rng.random()],
                                      rng.random(n) * rng.choice([1e-3, 1.0, 10.0])]))
        classes = rng.choice([-0.4, 0.8, np.nan, 0.0], size=n, p=[0.4, 0.3, 0.2, 0.1])
        listed = merge_arcs([Arc(t[k], t[k + 1] - t[k], c) for k, c in enumerate(classes)])
        runs = _runs(t, classes)
        assert [(a.start, a.duration) for a in runs] == [(a.start, a.duration) for a in listed]
        np.testing.assert_array_equal([a.u for a in runs], [a.u for a in listed])


def test_long_interior_runs_stay_free_and_coasting_is_an_arc_under_a_budget():
    t = np.arange(9.0)
    u = np.array([0.8, 0.3, 0.25, 0.3, 0.0, 0.0, -0.4, -0.4])
    arcs = arcs_from_control(t, u, (-0.4, 0.8), coast=True)
    assert [a.u for a in arcs[:1]] == [0.8] and arcs[1].free and arcs[1].duration == 3
    assert [a.u for a in arcs[2:]] == [0.0, -0.4]


def test_arcs_are_cut_at_turning_points_with_a_sub_mesh_per_swing():
    arcs = [Arc(0.0, 2.0, -0.4), Arc(2.0, 3.0, 0.8)]
    method = SwitchingTimes(intervals_per_swing=10)
    grid = switching_grid(arcs, [1.0, 3.5], method, ([0.0, 5.0], [9.81, 9.81], [0.1, 0.1]),
                          9.81)
    # period 2 pi at r = g: 10 per 2 pi seconds, so 1 s -> 2 intervals, 1.5 s -> 3
    assert grid.intervals == (2, 2, 3, 3) and grid.speeds == (-0.4, -0.4, 0.8, 0.8)
    assert grid.turning_nodes == (2, 7) and grid.free_durations


def test_switching_times_beat_the_mesh_and_resimulate_to_1e_7(mesh_solution):
    dec, values, run = mesh_solution
    sol = solve_switching_times(dec, values["t"], values["u"], values["x"])
    assert sol.run.success, sol.run.status
    assert sol.run.gain >= run.gain * (1 - 1e-6)
    resimulated, _ = _resimulated_gain(SHORT, sol.t, sol.u)
    assert abs(sol.run.gain / resimulated - 1) < 1e-7
    # every arc sits at a speed bound: bang-bang, with exact switching times
    assert all(a.u in (-0.4, 0.8) for a in sol.arcs if a.duration > 1e-9)
    assert sol.switch_times.size == len(sol.arcs) - 1


def test_the_answer_does_not_depend_on_the_sub_meshes_or_the_scheme(mesh_solution):
    dec, values, _ = mesh_solution
    start = (dec, values["t"], values["u"], values["x"])
    base = solve_switching_times(*start, method=SwitchingTimes())
    finer = solve_switching_times(*start, method=SwitchingTimes().refined())
    legendre = solve_switching_times(*start, method=SwitchingTimes(scheme="legendre"))
    assert base.run.success and finer.run.success and legendre.run.success
    assert finer.run.gain == pytest.approx(base.run.gain, rel=1e-5)
    assert legendre.run.gain == pytest.approx(base.run.gain, rel=1e-5)


@pytest.mark.slow
def test_turning_cuts_hold_the_tension_between_collocation_points():
    """A swing pumped to the 90-degree limit: with the arcs cut at its turning points the
    tension of the re-simulated trajectory (minimal exactly at the turning points) stays
    >= -1e-6, where the mesh solution's dips between collocation points."""
    problem = Problem(Pendulum(length=2.0, theta=1.2), horizon=Horizon(duration=12.0))
    dec = declare(problem)
    tr = Transcription(dec, Collocation(intervals=120))
    run = tr.solve(simulated_guess(tr, phase_locked_guess(problem, 120, 0.7)))
    values = tr.unpack(run.w)
    _, mesh_traj = _resimulated_gain(problem, values["t"], values["u"])
    sol = solve_switching_times(dec, values["t"], values["u"], values["x"],
                                mesh_traj.t_turn)
    assert sol.run.success, sol.run.status
    _, traj = _resimulated_gain(problem, sol.t, sol.u)
    turning_tension = 9.81 * np.cos(traj.x_turn[0]) + traj.x_turn[2] * traj.x_turn[1] ** 2
    assert turning_tension.min() >= -1e-6
    assert turning_tension.min() < 1e-3  # the bound is reached: the test is not vacuous


@pytest.mark.parametrize("where", ["inside", "first"])
def test_arcs_shorter_than_the_tolerance_are_merged_away(where):
    """A 5e-7 s let-out arc, inside the horizon or first: it is merged into its neighbour,
    the nodes, speeds and arcs still describe one control (the arcs read back from the
    nodes are the arcs reported), and the re-simulated energy moves by far less than the
    verification's tolerance (DOP853 through both controls)."""
    from ocp.arcs import SHORTEST_ARC, drop_short_arcs

    tiny = 5e-7
    if where == "inside":
        arcs = [Arc(0.0, 2.0, -0.4), Arc(2.0, tiny, 0.8), Arc(2.0 + tiny, 2.0 - tiny, -0.4),
                Arc(4.0, 2.0, 0.8)]
    else:
        arcs = [Arc(0.0, tiny, 0.8), Arc(tiny, 3.0 - tiny, -0.4), Arc(3.0, 3.0, 0.8)]
    t = np.unique(np.concatenate([np.linspace(a.start, a.end, 4) for a in arcs]))
    u = np.array([next(a.u for a in arcs if a.start <= mid < a.end)
                  for mid in 0.5 * (t[1:] + t[:-1])])
    x = np.vstack([t, t, t])
    t2, u2, x2, merged = drop_short_arcs(t, u, x, arcs)
    assert min(a.duration for a in merged) > SHORTEST_ARC
    assert t2[0] == 0.0 and t2[-1] == 6.0 and x2.shape == (3, t2.size)
    assert np.array_equal(x2[0], t2)  # the states kept are those of the nodes kept
    read_back = arcs_from_control(t2, u2, (-0.4, 0.8), coast=False)
    assert np.allclose([(a.start, a.end, a.u) for a in read_back],
                       [(a.start, a.end, a.u) for a in merged])
    energies = []
    for nodes, speeds in ((t, u), (t2, u2)):
        run = simulate_piecewise_constant(nodes, speeds, [0.2, 0.0, 10.0], rtol=1e-12)
        energies.append(angular_energy(run.theta[-1], run.omega[-1], run.r[-1], 9.81))
    assert energies[1] == pytest.approx(energies[0], rel=1e-6)


def test_no_short_arcs_leaves_the_solution_as_it_is():
    from ocp.arcs import drop_short_arcs

    t, u, x = np.array([0.0, 1.0, 2.0]), np.array([-0.4, 0.8]), np.zeros((3, 3))
    arcs = (Arc(0.0, 1.0, -0.4), Arc(1.0, 1.0, 0.8))
    assert drop_short_arcs(t, u, x, arcs) == (t, u, x, arcs)


@pytest.mark.parametrize("tiny_arcs, merged", [(1, True), (10, False)])
def test_short_arcs_stay_when_merging_them_breaks_a_bound(tiny_arcs, merged):
    """With the final-length bound met exactly, one 5e-7 s let-out arc merged away costs
    6e-7 m (within the 1e-6 tolerance: merged); ten cost 6e-6 m (beyond it: the solution
    is reported as solved, short arcs and all)."""
    from ocp.arcs import drop_short_arcs
    from ocp.problem import Limits
    from ocp.solve import _without_short_arcs

    tiny, arcs, start = 5e-7, [Arc(0.0, 1.0, -0.4)], 1.0
    for _ in range(tiny_arcs):
        arcs += [Arc(start, tiny, 0.8), Arc(start + tiny, 0.1 - tiny, -0.4)]
        start += 0.1
    arcs.append(Arc(start, 4.0 - start, 0.8))
    t = np.array([a.start for a in arcs] + [4.0])
    u = np.array([a.u for a in arcs])
    x = np.zeros((3, t.size))
    descent = float(np.sum(np.diff(t) * u))
    problem = Problem(Pendulum(length=10.0, theta=0.2),
                      Limits(min_descent_rate=descent / 4.0 - 1e-12), Horizon(duration=4.0))
    t2, u2, _, reported, check = _without_short_arcs(problem, t, u, x, arcs)
    assert (len(reported) < len(arcs)) is merged
    assert check.max_violation <= 1e-6  # verified either way
    if not merged:
        assert len(drop_short_arcs(t, u, x, arcs)[3]) < len(arcs)  # it would have merged
