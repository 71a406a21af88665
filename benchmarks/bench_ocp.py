"""Benchmark (not a test): one optimal-forcing problem, solved by every tool a user might pick.

The problem (the same for every tool): T = 60 s, theta(0) = 0.2 rad, omega(0) = 0,
r(0) = 10 m, -0.4 <= u <= 0.8 m/s, r(T) - r(0) >= 1 m (``min_descent_rate = 1/60``),
1 <= r <= 100 m, the taut cable ``g cos theta + r omega^2 >= 0`` and ``|theta| <= pi`` (the
project's defaults), u piecewise constant on N equal intervals, maximise E(T)/E(0). How each
peer states it: :mod:`benchmarks.peer_casadi` (rockit, Opti) and
:mod:`benchmarks.peer_control` (python-control).

Two comparisons:

1. **The best optimum** (issue 15: "on the benchmark problem, the project's optimum is at
   least the best that rockit and plain Opti reach; give those peers each of the project's
   starts as their initial guess, so that the comparison measures the solver and not the
   guess"). Every start of the project's search at N = ``PEER_SIZE`` -- the global stage's
   plan (:func:`ocp.global_search.plan_forcing`, averaged onto the mesh with
   :func:`ocp.guess.grid_average`) and :func:`ocp.guess.default_guesses` -- is given, with
   the states it produces, to rockit's direct collocation and multiple shooting and to the
   Opti loop at N = ``PEER_SIZE``, and to python-control at N = ``CONTROL_SIZE`` (its
   finite-difference SLSQP is far slower), each peer in one capped subprocess that builds
   its NLP once. Per peer: the best gain among the re-simulated controls that satisfy
   every constraint on the dense trajectory (to ``CONSTRAINT_TOLERANCE``), whether IPOPT
   converged or not, and the best at any violation (with the constraint it breaks most).
   Beside it: the project's :func:`ocp.solve.solve` (mesh gain and exact-switch gain, and
   the violation of its mesh solution). The checks: the project's reported gain is at least
   the best feasible peer's and, a stronger claim, the best peer's at any violation.
2. **Speed from one guess**, per N: the project end to end, one project IPOPT run, and
   every peer from the same guess -- the phase-locked law
   ``ocp.guess.phase_locked_guess(problem, N, 0.75)`` (one of the project's own starts)
   with its simulated states. Peers are timed end to end (declaration, transcription,
   solve); the project's one start is the IPOPT call alone (its build and guess are timed
   and reported beside it).

IPOPT options are the project's (``tol = constr_viol_tol = 1e-9``, ``mu_init = 1e-3``,
``max_iter = 1000``). Every gain reported is the re-simulated one: the tool's u through the
project's reference integrator (:func:`ocp.verify.verify_control`, DOP853 at rtol 1e-11;
python-control's piecewise-linear u through :func:`benchmarks.peer_control.resimulate`),
so a tool that lands on a worse local optimum, whose NLP gain is not what its u achieves, or
whose control breaks a constraint between its points, shows it. External tools run in
subprocesses with a wall-clock cap; in the speed comparison, once a run exceeds the cap or
its measured growth projects the next N beyond it, larger N are skipped for that tool.

Usage: ``python -m benchmarks.bench_ocp [--quick] [--cap SECONDS]``.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import selectors
import subprocess
import sys
import tempfile
import time
import warnings

import numpy as np

from benchmarks import peer_control
from benchmarks.peer_casadi import DEGREE, OptiPeer, RockitPeer, guess_from_control
from ocp.collocation import Transcription
from ocp.declaration import declare
from ocp.global_search import plan_forcing
from ocp.guess import default_guesses, grid_average, phase_locked_guess, simulated_guess
from ocp.problem import Collocation, Horizon, Limits, Pendulum, Problem
from ocp.solve import PLAN_LABEL, PROGRAMME, solve
from ocp.verify import CONSTRAINT_TOLERANCE, GAIN_TOLERANCE, verify_control

__all__ = ["run", "benchmark_problem", "shared_guess", "project_starts", "solve_external",
           "solve_from_starts", "EXTERNAL_TOOLS", "PROJECT_TOOL", "ONE_START_TOOL", "CASE",
           "PEERS_CASE", "BEST_CASE", "CHECKS", "PEER_SIZE", "CONTROL_SIZE"]

log = logging.getLogger(__name__)

CASE = "ocp_T60"
PEERS_CASE = "ocp_peer_starts"
BEST_CASE = "ocp_peer_best"
CHECKS = "ocp_checks"
PROJECT_TOOL = "poe-ocp solve (end to end)"
ONE_START_TOOL = "poe-ocp one start (IPOPT call alone)"
PROJECT_BEST_TOOL = "project solve (mesh stage, then exact switches)"
EXTERNAL_TOOLS = {
    "rockit_dc": "rockit DirectCollocation radau 3",
    "rockit_ms": "rockit MultipleShooting rk",
    "opti": "casadi Opti loop radau 3",
    "python_control": peer_control.TOOL,
}
SWITCH_PHASE = 0.75
"""Switch phase of the phase-locked guess of the speed comparison."""

PEER_SIZE = 400
"""N of the best-optimum comparison (the project's and the CasADi peers')."""
CONTROL_SIZE = 200
"""N of python-control in the best-optimum comparison."""
QUICK_STARTS = 3
"""Starts per peer with ``--quick`` (the plan and the first structured starts)."""
START_ALLOWANCE = 60.0
"""Seconds a peer's subprocess gets for its build and the starts' guesses, on top of the
cap of its first solve."""
GAIN_RTOL = 1e-6
"""The project's gain counts as at least a peer's when within this relative gap below it
(the verification tolerance: two tools at the same optimum re-simulate to about 1e-9)."""

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def benchmark_problem() -> Problem:
    """The benchmark's problem (see the module docstring)."""
    return Problem(Pendulum(length=10.0, theta=0.2, omega=0.0),
                   Limits(pull_speed=0.4, let_speed=0.8, min_descent_rate=1 / 60,
                          min_length=1.0, max_length=100.0),
                   Horizon(duration=60.0))


def shared_guess(problem: Problem, intervals: int) -> dict[str, np.ndarray]:
    """The speed comparison's guess: the phase-locked law at ``SWITCH_PHASE``, with its
    states (:func:`benchmarks.peer_casadi.guess_from_control`)."""
    return guess_from_control(problem, phase_locked_guess(problem, intervals, SWITCH_PHASE))


def project_starts(problem: Problem, intervals: int) -> dict[str, np.ndarray]:
    """Every start of the project's search as u on the mesh of ``intervals`` (label -> m/s):
    the global stage's plan averaged onto the mesh, then the structured starts."""
    plan = plan_forcing(problem, PROGRAMME, label=PLAN_LABEL)
    mesh = np.linspace(0.0, problem.horizon.duration, intervals + 1)
    return {PLAN_LABEL: grid_average(plan.t, plan.u, mesh),
            **default_guesses(problem, intervals)}


def _peer(tool: str, problem: Problem, intervals: int, first_guess: dict):
    """The peer's solver, built once: an object whose ``solve(guess)`` returns wall_s,
    iterations, status, success, nlp_gain and u, and whose ``split`` holds build times."""
    if tool in ("rockit_dc", "rockit_ms"):
        return RockitPeer(problem, intervals, tool.removeprefix("rockit_"), first_guess)
    if tool == "opti":
        return OptiPeer(problem, intervals)
    if tool == "python_control":
        return _ControlPeer(problem)
    raise ValueError(f"tool must be one of {sorted(EXTERNAL_TOOLS)}, got {tool!r}")


class _ControlPeer:
    """python-control declares and solves in one call: nothing to build apart."""

    def __init__(self, problem: Problem) -> None:
        self.problem, self.split = problem, {}

    def solve(self, guess: dict) -> dict:
        return peer_control.solve_control(self.problem, guess)


def solve_external(tool: str, intervals: int) -> dict:
    """Solve the benchmark problem with one external tool (a key of ``EXTERNAL_TOOLS``) from
    the shared guess, end to end.

    Returns wall_s (build and solve, s), split (s per phase), iterations, status, success,
    nlp_gain and u (N values, m/s; N + 1 for python-control). The guess is made before the
    clock starts.
    """
    problem = benchmark_problem()
    guess = shared_guess(problem, intervals)
    started = time.perf_counter()
    peer = _peer(tool, problem, intervals, guess)
    built = time.perf_counter()
    out = peer.solve(guess)
    split = {**peer.split, "solve": out["wall_s"]} if peer.split else out.get("split", {})
    return {**out, "wall_s": built - started + out["wall_s"], "split": split}


def solve_from_starts(tool: str, intervals: int, count: int | None = None):
    """Build the peer once, then solve from each of the project's starts; yields one dict
    per start (label, build_s, and :func:`solve_external`'s keys without split)."""
    problem = benchmark_problem()
    starts = list(project_starts(problem, intervals).items())[:count]
    guesses = [(label, guess_from_control(problem, u)) for label, u in starts]
    started = time.perf_counter()
    peer = _peer(tool, problem, intervals, guesses[0][1])
    build = time.perf_counter() - started
    for label, guess in guesses:
        out = peer.solve(guess)
        out.pop("split", None)
        yield {"label": label, "build_s": build, **out}


def _check(problem: Problem, mesh: np.ndarray, u, nlp_gain: float, status: str,
           resimulated=None) -> tuple[str, str, float, float]:
    """``(result, result_check, gain, violation)`` of a control: its re-simulated gain
    against the NLP's (``resimulated``: a re-simulation already made of the same control,
    with ``gain`` and ``max_violation``), and the constraint it breaks most, if any."""
    check = resimulated or verify_control(problem, mesh, np.asarray(u, dtype=float))
    gap = abs(nlp_gain - check.gain) / abs(check.gain)
    result = f"gain={check.gain:.6g} nlp={nlp_gain:.6g} status={status}"
    violations = getattr(check, "violations", None)
    if violations and check.max_violation > CONSTRAINT_TOLERANCE:
        result += f" worst='{max(violations, key=violations.get)}'"
    ok = gap <= GAIN_TOLERANCE and check.max_violation <= CONSTRAINT_TOLERANCE
    verdict = "verified" if ok else "NOT verified"
    return (result, f"{verdict}: gap {gap:.1e}, violation {check.max_violation:.1e}",
            check.gain, check.max_violation)


def _resimulated(tool: str, problem: Problem, mesh: np.ndarray, u):
    """python-control's u is linear between its mesh values; the others' piecewise
    constant (None: :func:`_check` re-simulates it)."""
    return peer_control.resimulate(problem, mesh, u) if tool == "python_control" else None


def _row(tool: str, n: int, wall: float, iterations: float, result: str, check: str,
         case: str = CASE) -> dict:
    return {"case": case, "tool": tool, "size": n, "wall_s": wall, "iterations": iterations,
            "result": result, "result_check": check}


def _project_rows(problem: Problem, n: int) -> tuple[list[dict], object]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a failed solve is still a row
        full = solve(problem, Collocation(degree=DEGREE, intervals=n))
    result, check, _, _ = _check(problem, full.t, full.u, full.gain, full.status,
                                 full.verification)
    rows = [_row(PROJECT_TOOL, n, full.solve_time_s, full.iterations,
                 f"{result} mesh={full.gain_mesh:.6g} runs={len(full.starts)}", check)]
    start = time.perf_counter()
    transcription = Transcription(declare(problem), Collocation(degree=DEGREE, intervals=n))
    built = time.perf_counter()
    w0 = simulated_guess(transcription, phase_locked_guess(problem, n, SWITCH_PHASE))
    guessed = time.perf_counter()
    one = transcription.solve(w0, label="phase-locked 0.75")
    solved = time.perf_counter()
    values = transcription.unpack(one.w)
    result, check, _, _ = _check(problem, values["t"], values["u"], one.gain, one.status)
    rows.append(_row(ONE_START_TOOL, n, solved - guessed, one.iterations,
                     f"{result} build_s={built - start:.3g} guess_s={guessed - built:.3g}",
                     check))
    return rows, full


def _child(arguments: list[str], cap: float,
           first_allowance: float = 0.0) -> tuple[list[dict], str]:
    """Run this module as a child, which prints one JSON line per solve; the lines it gave
    and, if it did not finish, why. The child is killed once ``cap`` seconds pass without a
    new line (``cap + first_allowance`` for the first)."""
    command = [sys.executable, "-m", "benchmarks.bench_ocp", *arguments]
    lines: list[dict] = []
    pending = b""
    with tempfile.TemporaryFile("w+") as errors, \
            subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE,
                             stderr=errors) as child, selectors.DefaultSelector() as selector:
        selector.register(child.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + cap + first_allowance
        while True:
            if not selector.select(timeout=max(0.0, deadline - time.monotonic())):
                child.kill()
                child.wait()
                return lines, f"TIMEOUT: killed at the {cap:g} s cap after {len(lines)} solves"
            chunk = os.read(child.stdout.fileno(), 1 << 16)  # unbuffered: select stays exact
            if not chunk:  # the child closed its output: it has finished
                break
            *complete, pending = (pending + chunk).split(b"\n")
            for line in complete:
                if line.startswith(b"{"):
                    lines.append(json.loads(line))
                    deadline = time.monotonic() + cap
        if child.wait() != 0:
            errors.seek(0)
            tail = (errors.read().strip().splitlines() or ["no output"])[-1]
            return lines, f"child exited {child.returncode}: {tail[:120]}"
    return lines, ""


def _external_row(problem: Problem, tool: str, n: int, cap: float) -> dict:
    started = time.perf_counter()
    lines, failure = _child(["--child", tool, str(n)], cap)
    if not lines:
        wall = time.perf_counter() - started if failure.startswith("TIMEOUT") else math.nan
        return _row(EXTERNAL_TOOLS[tool], n, wall, math.nan,
                    "status=timeout" if failure.startswith("TIMEOUT") else "status=crashed",
                    failure + (" (wall is a lower bound)" if math.isfinite(wall) else ""))
    out = lines[-1]
    mesh = np.linspace(0, problem.horizon.duration, n + 1)
    result, check, _, _ = _check(problem, mesh, out["u"], out["nlp_gain"], out["status"],
                                 _resimulated(tool, problem, mesh, out["u"]))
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


def _no_runs(expected: int, failure: str, wall: float = math.nan,
             build: float = math.nan) -> dict:
    """A peer's record before any of its starts is counted."""
    return {"gain": -math.inf, "label": "", "any_gain": -math.inf, "any_label": "",
            "any_violation": math.nan, "feasible": 0, "converged": 0, "solved": 0,
            "expected": expected, "wall_s": wall, "build_s": build, "failure": failure}


def _peer_rows(problem: Problem, tool: str, n: int, count: int | None,
               cap: float) -> tuple[list[dict], dict]:
    """Every start's row for one peer, and its record: the best feasible run (gain, label),
    the best at any violation (any_gain, any_label, any_violation), counts."""
    expected = count or len(project_starts(problem, n))
    log.info("bench_ocp: %s from %d starts at N = %d", EXTERNAL_TOOLS[tool], expected, n)
    started = time.perf_counter()
    arguments = ["--starts", tool, str(n)] + ([str(count)] if count else [])
    lines, failure = _child(arguments, cap, START_ALLOWANCE)
    mesh = np.linspace(0, problem.horizon.duration, n + 1)
    best = _no_runs(expected, failure, time.perf_counter() - started,
                    lines[0]["build_s"] if lines else math.nan)
    best["solved"] = len(lines)
    rows = []
    for out in lines:
        result, check, gain, violation = _check(problem, mesh, out["u"], out["nlp_gain"],
                                                out["status"],
                                                _resimulated(tool, problem, mesh, out["u"]))
        feasible = violation <= CONSTRAINT_TOLERANCE
        best["feasible"] += feasible
        best["converged"] += bool(out["success"])
        if feasible and gain > best["gain"]:
            best.update(gain=gain, label=out["label"])
        if gain > best["any_gain"]:
            best.update(any_gain=gain, any_label=out["label"], any_violation=violation)
        rows.append(_row(f"{EXTERNAL_TOOLS[tool]} from '{out['label']}'", n, out["wall_s"],
                         out["iterations"], f"{result} feasible={feasible}", check,
                         PEERS_CASE))
    return rows, best


def _mesh_violation(problem: Problem, project) -> float:
    """The largest constraint violation of the project's mesh-stage solution, re-simulated
    (``OCPResult.decision`` on the uniform mesh; NaN when the switching times were solved
    straight from a start, with no final-mesh NLP)."""
    if project.decision is None:
        return math.nan
    transcription = Transcription(declare(problem), project.method)
    values = transcription.unpack(project.decision)
    return verify_control(problem, values["t"], values["u"]).max_violation


def _best_rows(problem: Problem, project, bests: dict[str, dict]) -> list[dict]:
    """One row per peer (its best feasible gain, and its best at any violation), the
    project's, and the checks."""
    rows = []
    for tool, best in bests.items():
        expected = best["expected"]
        rows.append(_row(EXTERNAL_TOOLS[tool], best["n"], best["wall_s"], math.nan,
                         f"gain={best['gain']:.6g} start='{best['label']}' "
                         f"any_gain={best['any_gain']:.6g} any_start='{best['any_label']}' "
                         f"any_violation={best['any_violation']:.2g} "
                         f"feasible={best['feasible']}/{expected} "
                         f"converged={best['converged']}/{expected} "
                         f"solved={best['solved']}/{expected} build_s={best['build_s']:.3g}",
                         best["failure"] or "every start solved", BEST_CASE))
    n = project.method.intervals
    mesh_violation = _mesh_violation(problem, project)
    rows.append(_row(PROJECT_BEST_TOOL, n, project.solve_time_s, project.iterations,
                     f"gain={project.resimulated_gain:.6g} mesh={project.gain_mesh:.6g} "
                     f"nlp_gap={project.gain_error:.1e} "
                     f"max_violation={project.verification.max_violation:.1e} "
                     f"mesh_violation={mesh_violation:.2g}",
                     "verified" if project.verified else "NOT verified", BEST_CASE))
    if bests:
        rows += _peer_checks(project, bests)
    return rows


def _peer_checks(project, bests: dict[str, dict]) -> list[dict]:
    """The project's reported gain against the best feasible peer (the issue's check) and,
    a stronger claim, against the best peer at any constraint violation."""
    n = project.method.intervals
    rows = []
    for label, key in (("reported (exact switches) >= best feasible peer", ""),
                       ("reported (exact switches) >= best peer, constraints ignored",
                        "any_")):
        tool = max(bests, key=lambda t, key=key: bests[t][f"{key}gain"])
        top = bests[tool]
        gain, peer_gain = project.resimulated_gain, top[f"{key}gain"]
        ok = project.verified and gain >= peer_gain * (1 - GAIN_RTOL)
        rows.append(_row(f"benchmark problem at N = {n}: project's {label}", n, math.nan,
                         math.nan,
                         f"project={gain:.8g} best_peer={peer_gain:.8g} "
                         f"peer='{EXTERNAL_TOOLS[tool]}' start='{top[key + 'label']}' "
                         f"gap={gain / peer_gain - 1:+.2e}",
                         f"{'PASS' if ok else 'FAIL'} (within {GAIN_RTOL:g})", CHECKS))
    return rows


def run(quick: bool = False, cap: float | None = None) -> list[dict]:
    """Both comparisons; rows with keys case, tool, size, wall_s, iterations, result,
    result_check.

    Parameters
    ----------
    quick : bool
        Speed comparison at N = 200, 400 for the project and 400 for the peers (else 200,
        400, 800, 1600 for all); best-optimum comparison at N = 200 from the first
        ``QUICK_STARTS`` starts, without python-control (else every start at ``PEER_SIZE``,
        python-control at ``CONTROL_SIZE``).
    cap : float, optional
        Wall-clock cap per external run (per start in the best-optimum comparison), s
        (default 40 quick, 120 full).
    """
    sizes = [200, 400] if quick else [200, 400, 800, 1600]
    external_sizes = [400] if quick else sizes
    cap = cap if cap is not None else (40.0 if quick else 120.0)
    peer_size, count = (200, QUICK_STARTS) if quick else (PEER_SIZE, None)
    problem = benchmark_problem()
    rows, solved = [], {}
    for n in sizes:
        log.info("bench_ocp: poe-ocp, N = %d", n)
        project_rows, solved[n] = _project_rows(problem, n)
        rows += project_rows
    for tool in EXTERNAL_TOOLS:
        rows += _external_rows(problem, tool, external_sizes, cap)
    bests = {}
    for tool in EXTERNAL_TOOLS:
        n = CONTROL_SIZE if tool == "python_control" else peer_size
        if tool == "python_control" and quick:
            continue
        timed_out = [r for r in rows if r["tool"] == EXTERNAL_TOOLS[tool] and r["size"] == n
                     and r["result"] == "status=timeout"]
        if timed_out:  # one start from the shared guess did not fit the cap: nor will others
            bests[tool] = _no_runs(count or len(project_starts(problem, n)),
                                   f"skipped: from the shared guess at N = {n} it exceeded "
                                   f"the {cap:g} s cap")
            bests[tool]["n"] = n
            continue
        peer_rows, bests[tool] = _peer_rows(problem, tool, n, count, cap)
        bests[tool]["n"] = n
        rows += peer_rows
    rows += _best_rows(problem, solved[peer_size], bests)
    return rows


def _main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N <= 400, three starts")
    parser.add_argument("--cap", type=float, default=None, help="cap per external run, s")
    parser.add_argument("--child", nargs=2, metavar=("TOOL", "N"), help=argparse.SUPPRESS)
    parser.add_argument("--starts", nargs="+", metavar="TOOL N [COUNT]",
                        help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(solve_external(args.child[0], int(args.child[1]))))
        return
    if args.starts:
        tool, n, *count = args.starts
        for out in solve_from_starts(tool, int(n), int(count[0]) if count else None):
            print(json.dumps(out), flush=True)
        return
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    for row in run(args.quick, args.cap):
        print(row)


if __name__ == "__main__":
    _main()
