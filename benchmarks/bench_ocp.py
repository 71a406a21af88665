"""Benchmark (not a test): one optimal-forcing problem, solved by every tool a user might pick.

The problem (the same for every tool): T = 60 s, theta(0) = 0.2 rad, omega(0) = 0,
r(0) = 10 m, -0.4 <= u <= 0.8 m/s, r(T) - r(0) >= 1 m (``min_descent_rate = 1/60``),
1 <= r <= 100 m, u piecewise constant on N equal intervals, maximise E(T)/E(0).

Tools and what each gets:

- ``poe-ocp solve``: :func:`ocp.solve.solve` end to end (its own multi-start and mesh
  continuation); the time is ``result.solve_time_s`` (every NLP built and every start run).
- ``poe-ocp one start``: one :meth:`ocp.collocation.Transcription.solve` from the guess
  below; the time is the IPOPT call alone (the build and the guess are timed and reported
  beside it, not included).
- ``rockit DirectCollocation`` (radau, degree 3) and ``rockit MultipleShooting`` (rk, one
  RK4 step per interval, rockit's default): the rockit declaration, transcription and
  solve, end to end.
- ``casadi Opti loop``: the transcription a CasADi user writes in an afternoon: Opti
  variables, a Python loop over the intervals adding the Radau collocation equations
  (``casadi.collocation_coeff``), IPOPT. Declaration and solve, end to end.
- ``python-control``: ``control.optimal.solve_ocp`` on a ``NonlinearIOSystem`` of the
  pendulum (:mod:`benchmarks.peer_control`: its own trapezoidal collocation and SLSQP; its
  u is linear between the mesh points, and is re-simulated as such).

The guess, identical for every tool except the end-to-end ``solve`` (which makes its own):
the phase-locked feedback law ``ocp.guess.phase_locked_guess(problem, N, 0.75)`` (one of
the project's own starts), simulated into states by the project's RK4
(``ocp.guess.simulated_guess``, 4 sub-steps per interval) at the mesh and Radau points.
The project and Opti get that vector directly; rockit gets u as an N-vector and the states
as a linear interpolant in ``ocp.t`` through exactly those mesh and collocation samples
(rockit 0.6.7's numeric state guess for DirectCollocation fails: ``kron`` is not imported
in ``direct_collocation.py``), so its collocation states start at the same values.
IPOPT options are the project's (``tol = constr_viol_tol = 1e-9``, ``mu_init = 1e-3``,
``max_iter = 1000``). Path bounds on r: the project and Opti bound every collocation state,
rockit its control grid (r stays far from both bounds here).

Every gain reported is the re-simulated one: the tool's u through the project's reference
integrator (:func:`ocp.verify.verify_control`, DOP853 at rtol 1e-11), so a faster tool
that lands on a worse local optimum, or whose NLP gain is not what its u achieves, shows
it. External tools run in a subprocess with a wall-clock cap; once a run exceeds the cap,
or its measured growth projects the next N beyond it, larger N are skipped for that tool
and the row says so.

Usage: ``python -m benchmarks.bench_ocp [--quick] [--cap SECONDS]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import subprocess
import sys
import time
import warnings

import casadi as ca
import numpy as np

from benchmarks import peer_control
from models.dynamics import angular_energy
from ocp.collocation import IPOPT_DEFAULTS, Transcription
from ocp.guess import phase_locked_guess, simulated_guess
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.solve import solve
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE, Verification, verify_control

__all__ = ["run", "benchmark_problem", "shared_guess", "solve_external", "EXTERNAL_TOOLS",
           "PROJECT_TOOL", "ONE_START_TOOL", "CASE"]

log = logging.getLogger(__name__)

CASE = "ocp_T60"
PROJECT_TOOL = "poe-ocp solve (end to end)"
ONE_START_TOOL = "poe-ocp one start (IPOPT call alone)"
EXTERNAL_TOOLS = {
    "rockit_dc": "rockit DirectCollocation radau 3",
    "rockit_ms": "rockit MultipleShooting rk",
    "opti": "casadi Opti loop radau 3",
    "python_control": peer_control.TOOL,
}
SWITCH_PHASE = 0.75
"""Switch phase of the phase-locked guess that every tool starts from."""

IPOPT_OPTIONS = IPOPT_DEFAULTS
"""The options of :class:`ocp.collocation.Transcription`, given to every other tool too."""

DEGREE = 3
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def benchmark_problem() -> Problem:
    """The benchmark's problem (see the module docstring)."""
    return Problem(Pendulum(length=10.0, theta=0.2, omega=0.0),
                   Limits(pull_speed=0.4, let_speed=0.8, min_descent_rate=1 / 60,
                          min_length=1.0, max_length=100.0),
                   Horizon(duration=60.0))


def shared_guess(problem: Problem, intervals: int) -> dict[str, np.ndarray]:
    """The guess every tool gets: u (N,), x (3, N+1), xc (3, d, N), w0 (project layout),
    mesh (N+1,) and collocation times (d, N)."""
    transcription = Transcription(problem, Collocation(degree=DEGREE, intervals=intervals))
    u = phase_locked_guess(problem, intervals, SWITCH_PHASE)
    w0 = simulated_guess(transcription, u)
    values = transcription.layout.unpack(w0)
    return {"u": values["u"], "x": values["x"], "xc": values["xc"], "w0": w0,
            "mesh": transcription.mesh, "times": transcription.collocation_times}


def _gain_expression(problem: Problem, x_final) -> ca.MX:
    pend = problem.pendulum
    return angular_energy(x_final[0], x_final[1], x_final[2], pend.g) / pend.initial_energy


def _rhs(problem: Problem, x, u):
    g = problem.pendulum.g
    return ca.vertcat(x[1], (-2 * u * x[1] - g * ca.sin(x[0])) / x[2], u)


def _state_interpolant(guess: dict, ocp_t) -> ca.MX:
    """The guess's states as a linear interpolant in time, exact at its samples."""
    x, xc = guess["x"], guess["xc"]
    times = np.concatenate([guess["mesh"][:-1, None], guess["times"].T], axis=1).ravel()
    data = np.concatenate([x[:, :-1, None], xc.transpose(0, 2, 1)], axis=2).reshape(3, -1)
    times, data = np.append(times, guess["mesh"][-1]), np.hstack([data, x[:, -1:]])
    order = np.argsort(times, kind="stable")
    times, data = times[order], data[:, order]
    keep = np.concatenate([[True], np.diff(times) > 1e-9])  # Radau's last point = next mesh
    return ca.vertcat(*[ca.interpolant(f"guess_{i}", "linear", [times[keep]], data[i, keep])(
        ocp_t) for i in range(3)])


def _solve_rockit(problem: Problem, guess: dict, scheme: str) -> dict:
    import rockit

    n = guess["u"].size
    lim, pend = problem.limits, problem.pendulum
    start = time.perf_counter()
    ocp = rockit.Ocp(T=problem.horizon.duration)
    x, u = ocp.state(3), ocp.control()
    ocp.set_der(x, _rhs(problem, x, u))
    ocp.subject_to(ocp.at_t0(x) == ca.DM(pend.initial_state))
    ocp.subject_to((-lim.pull_speed <= u) <= lim.let_speed)
    ocp.subject_to((lim.min_length <= x[2]) <= lim.max_length)
    low, high = problem.final_length_bounds
    ocp.subject_to((low <= ocp.at_tf(x[2])) <= high)
    ocp.add_objective(-_gain_expression(problem, ocp.at_tf(x)))
    ocp.solver("ipopt", dict(IPOPT_OPTIONS))
    ocp.method(rockit.DirectCollocation(N=n, degree=DEGREE, scheme="radau") if scheme == "dc"
               else rockit.MultipleShooting(N=n, intg="rk"))
    ocp.set_initial(u, guess["u"])
    ocp.set_initial(x, _state_interpolant(guess, ocp.t))
    declared = time.perf_counter()
    ocp._transcribed  # noqa: B018  (rockit transcribes lazily; force it to time it apart)
    transcribed = time.perf_counter()
    try:
        sol = ocp.solve()
    except RuntimeError:  # rockit raises when IPOPT fails; keep the last iterate
        sol = ocp.non_converged_solution
    done = time.perf_counter()
    stats = sol.stats
    _, u_sampled = sol.sample(u, grid="control")
    return {"wall_s": done - start, "split": {"declare": declared - start,
                                              "transcribe": transcribed - declared,
                                              "solve": done - transcribed},
            "iterations": int(stats["iter_count"]), "status": str(stats["return_status"]),
            "success": bool(stats["success"]), "nlp_gain": -float(sol.value(ocp.objective)),
            "u": np.asarray(u_sampled, dtype=float).ravel()[:n].tolist()}


def _opti_intervals(problem: Problem, opti: ca.Opti, X, U, guess: dict, h: float) -> None:
    """One Python loop over the intervals: collocation equations, continuity, bounds."""
    tau = ca.collocation_points(DEGREE, "radau")
    C, D, _ = ca.collocation_coeff(tau)
    lim = problem.limits
    for k in range(U.numel()):
        Xc = opti.variable(3, DEGREE)
        Z = ca.horzcat(X[:, k], Xc)
        slopes = Z @ C
        for j in range(DEGREE):
            opti.subject_to(slopes[:, j] == h * _rhs(problem, Xc[:, j], U[k]))
        opti.subject_to(Z @ D == X[:, k + 1])
        opti.subject_to(opti.bounded(lim.min_length, Xc[2, :], lim.max_length))
        opti.set_initial(Xc, guess["xc"][:, :, k])


def _solve_opti(problem: Problem, guess: dict) -> dict:
    n = guess["u"].size
    lim, pend = problem.limits, problem.pendulum
    start = time.perf_counter()
    opti = ca.Opti()
    X, U = opti.variable(3, n + 1), opti.variable(n)
    _opti_intervals(problem, opti, X, U, guess, problem.horizon.duration / n)
    opti.subject_to(X[:, 0] == ca.DM(pend.initial_state))
    opti.subject_to(opti.bounded(-lim.pull_speed, U, lim.let_speed))
    opti.subject_to(opti.bounded(lim.min_length, X[2, :], lim.max_length))
    low, high = problem.final_length_bounds
    opti.subject_to(opti.bounded(low, X[2, -1], high))
    gain = _gain_expression(problem, X[:, -1])
    opti.minimize(-gain)
    opti.set_initial(X, guess["x"])
    opti.set_initial(U, guess["u"])
    opti.solver("ipopt", dict(IPOPT_OPTIONS))
    declared = time.perf_counter()
    try:
        sol = opti.solve()
    except RuntimeError:  # Opti raises when IPOPT fails; keep the last iterate
        sol = opti.debug
    done = time.perf_counter()
    stats = sol.stats()
    return {"wall_s": done - start, "split": {"declare": declared - start,
                                              "solve": done - declared},
            "iterations": int(stats["iter_count"]), "status": str(stats["return_status"]),
            "success": bool(stats["success"]), "nlp_gain": float(sol.value(gain)),
            "u": np.asarray(sol.value(U), dtype=float).ravel().tolist()}


def solve_external(tool: str, intervals: int) -> dict:
    """Solve the benchmark problem with one external tool (a key of ``EXTERNAL_TOOLS``).

    Returns wall_s (s), split (s per phase), iterations, status, success, nlp_gain and u
    (N values, m/s). The guess is made before the clock starts.
    """
    problem = benchmark_problem()
    guess = shared_guess(problem, intervals)
    if tool == "opti":
        return _solve_opti(problem, guess)
    if tool in ("rockit_dc", "rockit_ms"):
        return _solve_rockit(problem, guess, tool.removeprefix("rockit_"))
    if tool == "python_control":
        return peer_control.solve_control(problem, guess)
    raise ValueError(f"tool must be one of {sorted(EXTERNAL_TOOLS)}, got {tool!r}")


def _check(problem: Problem, mesh: np.ndarray, u: np.ndarray, nlp_gain: float,
           status: str, check: Verification | None = None) -> tuple[str, str]:
    """``(result, result_check)`` of a control: its re-simulated gain against the NLP's
    (``check``: a re-simulation already made of the same control)."""
    check = check or verify_control(problem, mesh, np.asarray(u, dtype=float))
    gap = abs(nlp_gain - check.gain) / abs(check.gain)
    result = f"gain={check.gain:.6g} nlp={nlp_gain:.6g} status={status}"
    ok = gap <= GAIN_TOLERANCE and check.max_violation <= CONSTRAINT_TOLERANCE
    verdict = "verified" if ok else "NOT verified"
    return result, f"{verdict}: gap {gap:.1e}, violation {check.max_violation:.1e}"


def _row(tool: str, n: int, wall: float, iterations: float, result: str, check: str) -> dict:
    return {"case": CASE, "tool": tool, "size": n, "wall_s": wall, "iterations": iterations,
            "result": result, "result_check": check}


def _project_rows(problem: Problem, n: int) -> list[dict]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a failed solve is still a row
        full = solve(problem, Collocation(degree=DEGREE, intervals=n))
    result, check = _check(problem, full.t, full.u, full.gain, full.status,
                           full.verification)
    rows = [_row(PROJECT_TOOL, n, full.solve_time_s, full.iterations,
                 f"{result} starts={len(full.starts)}", check)]
    start = time.perf_counter()
    transcription = Transcription(problem, Collocation(degree=DEGREE, intervals=n))
    built = time.perf_counter()
    w0 = simulated_guess(transcription, phase_locked_guess(problem, n, SWITCH_PHASE))
    guessed = time.perf_counter()
    one = transcription.solve(w0)
    solved = time.perf_counter()
    u = transcription.layout.unpack(one["w"])["u"]
    result, check = _check(problem, transcription.mesh, u, one["gain"], one["status"])
    rows.append(_row(ONE_START_TOOL, n, solved - guessed, one["iterations"],
                     f"{result} build_s={built - start:.3g} guess_s={guessed - built:.3g}",
                     check))
    return rows


def _external_row(problem: Problem, tool: str, n: int, cap: float) -> dict:
    command = [sys.executable, "-m", "benchmarks.bench_ocp", "--child", tool, str(n)]
    started = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True,
                              timeout=cap, check=False)
    except subprocess.TimeoutExpired:
        wall = time.perf_counter() - started
        return _row(EXTERNAL_TOOLS[tool], n, wall, math.nan, "status=timeout",
                    f"TIMEOUT: killed at the {cap:g} s cap (wall is a lower bound)")
    lines = done.stdout.strip().splitlines()
    if done.returncode != 0 or not lines:
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        return _row(EXTERNAL_TOOLS[tool], n, math.nan, math.nan, "status=crashed",
                    f"child exited {done.returncode}: {tail[:120]}")
    out = json.loads(lines[-1])
    mesh = np.linspace(0, problem.horizon.duration, n + 1)
    resimulated = (peer_control.resimulate(problem, mesh, out["u"])
                   if tool == "python_control" else None)  # its u: linear, at the mesh points
    result, check = _check(problem, mesh, out["u"], out["nlp_gain"], out["status"],
                           resimulated)
    split = " ".join(f"{k}_s={v:.3g}" for k, v in out["split"].items())
    return _row(EXTERNAL_TOOLS[tool], n, out["wall_s"], out["iterations"],
                f"{result} {split}", check)


def _skip_reason(walls: list[tuple[int, float]], n: int, cap: float) -> str:
    """Why a tool skips size ``n`` given its measured (size, wall) so far, or ''."""
    if not walls:
        return ""
    n_last, last = walls[-1]
    if not math.isfinite(last) or last > cap:
        return f"skipped: the run at N = {n_last} exceeded the {cap:g} s cap"
    if len(walls) >= 2 and math.isfinite(walls[-2][1]) and walls[-2][1] > 0:
        n_prev, prev = walls[-2]
        exponent = max(1.0, math.log(last / prev) / math.log(n_last / n_prev))
    else:
        exponent = 1.0
    projected = last * (n / n_last) ** exponent
    if projected > cap:
        return (f"skipped: projected {projected:.0f} s (N^{exponent:.2f} from the measured "
                f"runs) > the {cap:g} s cap")
    return ""


def _external_rows(problem: Problem, tool: str, sizes: list[int], cap: float) -> list[dict]:
    rows, walls = [], []
    for n in sizes:
        reason = _skip_reason(walls, n, cap)
        if reason:
            rows.append(_row(EXTERNAL_TOOLS[tool], n, math.nan, math.nan, "status=skipped",
                             reason))
            continue
        log.info("bench_ocp: %s, N = %d", EXTERNAL_TOOLS[tool], n)
        rows.append(_external_row(problem, tool, n, cap))
        walls.append((n, rows[-1]["wall_s"]))
    return rows


def run(quick: bool = False, cap: float | None = None) -> list[dict]:
    """Solve the benchmark problem with every tool at every size; rows with keys case, tool,
    size, wall_s, iterations, result, result_check.

    Parameters
    ----------
    quick : bool
        N = 200, 400 for the project and 400 for the external tools (else 200, 400, 800,
        1600 for all).
    cap : float, optional
        Wall-clock cap per external run, s (default 40 quick, 120 full).
    """
    sizes = [200, 400] if quick else [200, 400, 800, 1600]
    external_sizes = [400] if quick else sizes
    cap = cap if cap is not None else (40.0 if quick else 120.0)
    problem = benchmark_problem()
    rows = []
    for n in sizes:
        log.info("bench_ocp: poe-ocp, N = %d", n)
        rows += _project_rows(problem, n)
    for tool in EXTERNAL_TOOLS:
        rows += _external_rows(problem, tool, external_sizes, cap)
    return rows


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N <= 400")
    parser.add_argument("--cap", type=float, default=None, help="cap per external run, s")
    parser.add_argument("--child", nargs=2, metavar=("TOOL", "N"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(solve_external(args.child[0], int(args.child[1]))))
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    for row in run(args.quick, args.cap):
        print(row)


if __name__ == "__main__":
    _main()
