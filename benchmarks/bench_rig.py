"""Benchmark (not a test): the optimum on a real rig, against the damping and the winch.

On the default problem (``study/examples/default.toml``), two parts:

**damping**, for each linear damping b in ``DAMPINGS`` (1/s):

- the optimum for that rig, :func:`ocp.solve.solve` end to end (verified by DOP853 on the
  damped dynamics, with the sign rule of its certificate, whose costates come from the
  NLP's multipliers of the damped dynamics);
- the ideal optimum's schedule replayed open loop on the damped rig (what the rig gets if
  nobody re-optimises);
- at ``COMPARE_DAMPINGS``, the paper's impulse heuristic on the damped rig against the OCP
  on identical terms (:func:`study.compare.compare_forcings`: the heuristic's own descent
  and cable travel).

**winch**, for each winch acceleration a_max in ``WINCH_ACCELERATIONS`` (m/s^2):

- the mesh-stage optimum with u a state and a = r'' the control (:mod:`ocp.winch`, N =
  400, started from the ideal optimum), re-simulated by DOP853 with its exact tension, and
  its solve time against the ideal solve's;
- the paper's heuristic with trapezoidal impulses (a rate-limited winch,
  :func:`models.heuristic.simulate_heuristic_reference`), with and without damping.

Writes ``rig_damping.csv``, ``rig_winch.csv``, ``rig_heuristic_winch.csv``,
``rig_damping.png``, ``rig_winch.png`` and ``rig_damping.md`` / ``rig_winch.md`` into
``--out`` (default ``results/bench``) and returns rows for :mod:`benchmarks.run`.

``--part where-taut`` prints, for the winch's optimum at 10 m/s^2, how long it keeps the
cable taut only because r'' < 0 (:func:`where_taut`).

Usage: ``python -m benchmarks.bench_rig [--part damping|winch|where-taut|all] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import logging
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd

from models.heuristic import simulate_heuristic_reference
from ocp.solve import solve
from ocp.verify import verify_control
from study.compare import HEURISTIC_PHASES, compare_forcings
from study.config import EXAMPLE_CONFIG, load_config
from study.io import write_csv, write_text

log = logging.getLogger("benchmarks.bench_rig")

DAMPINGS = (0.0, 0.001, 0.003, 0.01, 0.03)
"""Linear damping b of the issue's table, 1/s."""

COMPARE_DAMPINGS = (0.01,)
"""Dampings at which the heuristic is compared with the OCP on identical terms (two more
OCP solves each; the ideal model's comparison is the solve command's, results/solve)."""

WINCH_ACCELERATIONS = (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, math.inf)
"""Winch accelerations of the issue's table, m/s^2 (inf: the speed jumps)."""

OUT = Path(__file__).resolve().parent.parent / "results" / "bench"


def _with_damping(problem, damping: float):
    return replace(problem, pendulum=replace(problem.pendulum, damping=damping))


def _damping_row(problem, method, ideal, damping: float, compare: bool) -> dict:
    rig = _with_damping(problem, damping)
    started = time.perf_counter()
    best = solve(rig, method)
    wall = time.perf_counter() - started
    replay = verify_control(rig, ideal.t, ideal.u)
    row = {"damping": damping, "gain": best.resimulated_gain, "nlp_gain": best.gain,
           "status": best.status, "verified": best.verified,
           "min_tension": best.verification.min_tension,
           "max_violation": best.verification.max_violation,
           "certificate_agreement": best.certificate.agreement if best.certificate else
           float("nan"), "arcs": len(best.arcs), "solve_s": wall,
           "ideal_schedule_replayed": replay.gain}
    if compare:
        table = compare_forcings(rig, method).table.set_index("forcing")
        row.update(heuristic=table.loc["heuristic", "gain"],
                   ocp_same_terms_budget=table.loc["ocp_stroke_budget", "gain"],
                   ocp_same_terms_free=table.loc["ocp_free", "gain"],
                   same_terms_verified=bool(table.loc["ocp_stroke_budget", "verified"]
                                            and table.loc["ocp_free", "verified"]))
    return row


def _winch_rows(problem, dampings, accelerations) -> list[dict]:
    pend, lim, T = problem.pendulum, problem.limits, problem.horizon.duration
    rows = []
    for damping in dampings:
        for a_max in accelerations:
            run = simulate_heuristic_reference(
                pend.initial_state, T, *HEURISTIC_PHASES, g=pend.g, pull_speed=lim.pull_speed,
                let_speed=lim.let_speed, damping=damping, max_acceleration=a_max,
                t_eval=np.linspace(0.0, T, int(round(T / 1e-3)) + 1))
            energy = 0.5 * run.r**2 * run.omega**2 + pend.g * run.r * (1 - np.cos(run.theta))
            rows.append({"damping": damping, "max_acceleration": a_max,
                         "heuristic_gain": float(energy[-1] / pend.initial_energy),
                         "min_exact_tension": _least_tension(run, pend.g, a_max),
                         "success": run.success})
    return rows


def _least_tension(run, g: float, a_max: float) -> float:
    """Smallest ``g cos theta + r omega^2 - r''`` on the 1-ms samples, m/s^2; NaN for
    jumps of u (inf: the impulse of r'' is unbounded). ``r''`` is piecewise constant, so
    of the differences on either side of a sample one is exact (the other may straddle a
    corner of the trapezoid); the larger is taken."""
    if math.isinf(a_max):
        return float("nan")
    slope = np.diff(run.u) / np.diff(run.t)
    r_ddot = np.maximum(np.append(slope, slope[-1]), np.insert(slope, 0, slope[0]))
    return float(np.min(g * np.cos(run.theta) + run.r * run.omega**2 - r_ddot))


def _winch_solves(problem, method, ideal, ideal_wall: float) -> list[dict]:
    from ocp.winch import solve_winch

    rows = []
    for a_max in WINCH_ACCELERATIONS:
        if math.isinf(a_max):
            rows.append({"max_acceleration": a_max, "gain": ideal.resimulated_gain,
                         "nlp_gain": ideal.gain, "status": ideal.status,
                         "verified": ideal.verified,
                         "min_tension": ideal.verification.min_tension,
                         "max_violation": ideal.verification.max_violation,
                         "solve_s": ideal_wall, "time_ratio": 1.0, "iterations": -1,
                         "stage": "ideal: ocp.solve (four stages), tension without r''"})
            continue
        log.info("bench_rig: winch a_max %g", a_max)
        res = solve_winch(problem, a_max, method, start=(ideal.t, ideal.u))
        rows.append({"max_acceleration": a_max, "gain": res.resimulated_gain,
                     "nlp_gain": res.gain, "status": res.status, "verified": res.verified,
                     "min_tension": res.min_tension, "max_violation": res.max_violation,
                     "solve_s": res.solve_time_s, "time_ratio": res.solve_time_s / ideal_wall,
                     "iterations": res.iterations,
                     "stage": "ocp.winch mesh stage, exact tension"})
    return rows


def _plot_damping(frame: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    b = frame.damping.to_numpy()
    x = np.where(b > 0, b, 3e-4)  # b = 0 drawn at the left edge of the log axis
    ax.loglog(x, frame.gain, "o-", label="optimum for the rig (verified)")
    ax.loglog(x, frame.ideal_schedule_replayed, "s--", label="ideal optimum replayed")
    if "heuristic" in frame:
        ax.loglog(x, frame.heuristic, "^:", label="heuristic (paper's phases)")
        ax.loglog(x, frame.ocp_same_terms_budget, "v-.", label="OCP on the heuristic's terms")
    ax.set_xlabel("damping b, 1/s (b = 0 drawn at 3e-4)")
    ax.set_ylabel("E(T)/E(0)")
    ax.set_title("Default problem on a damped rig", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_winch(frame: pd.DataFrame, heuristic: pd.DataFrame, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    a = frame.max_acceleration.to_numpy()
    left.semilogx(np.where(np.isinf(a), 200.0, a), frame.gain, "o-",
                  label="OCP (mesh stage; inf: the ideal four stages)")
    left.set_xlabel("winch acceleration a_max, m/s^2 (inf drawn at 200)")
    left.set_ylabel("E(T)/E(0), re-simulated")
    left.legend(fontsize=8)
    for damping, part in heuristic.groupby("damping"):
        a = part.max_acceleration.to_numpy()
        right.semilogx(np.where(np.isinf(a), 200.0, a), part.heuristic_gain, "o-",
                       label=f"heuristic, b = {damping:g} 1/s")
    right.set_xlabel("winch acceleration a_max, m/s^2 (inf drawn at 200)")
    right.set_ylabel("E(T)/E(0), trapezoidal impulses")
    right.legend(fontsize=8)
    fig.suptitle("Default problem with a winch of finite acceleration", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _markdown(title: str, tables: list[tuple[str, pd.DataFrame]], command: str) -> str:
    lines = [f"# {title}", "", f"Generated by `{command}` (benchmarks/bench_rig.py).", ""]
    for heading, frame in tables:
        lines += [f"## {heading}", "", "| " + " | ".join(map(str, frame.columns)) + " |",
                  "|" + "---|" * len(frame.columns)]
        lines += ["| " + " | ".join(_cell(v) for v in row) + " |"
                  for row in frame.itertuples(index=False)]
        lines.append("")
    return "\n".join(lines)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    return str(value)


def run_damping(out: Path) -> list[dict]:
    """The damping part: tables, figure, and rows with the benchmark columns."""
    problem, method = load_config(EXAMPLE_CONFIG)
    ideal = solve(problem, method)
    rows = []
    for damping in DAMPINGS:
        log.info("bench_rig: damping %g", damping)
        rows.append(_damping_row(problem, method, ideal, damping,
                                 compare=damping in COMPARE_DAMPINGS))
    frame = pd.DataFrame(rows)
    write_csv(out / "rig_damping.csv", frame)
    _plot_damping(frame, out / "rig_damping.png")
    write_text(out / "rig_damping.md", _markdown(
        "The default problem on a damped rig", [("Gain against the damping b", frame)],
        "python -m benchmarks.bench_rig --part damping"))
    return [{"case": "rig_damping", "tool": "poe-ocp solve, damped rig", "size": 400,
             "wall_s": r["solve_s"], "iterations": r["arcs"],
             "result": f"b={r['damping']:g} gain={r['gain']:.6g} verified={r['verified']} "
                       f"agreement={r['certificate_agreement']:.3g}",
             "result_check": _tension_check(r["min_tension"])} for r in rows]


def run_winch(out: Path) -> list[dict]:
    """The winch part: tables, figure, and rows with the benchmark columns."""
    problem, method = load_config(EXAMPLE_CONFIG)
    started = time.perf_counter()
    ideal = solve(problem, method)
    ideal_wall = time.perf_counter() - started
    frame = pd.DataFrame(_winch_solves(problem, method, ideal, ideal_wall))
    heuristic = pd.DataFrame(_winch_rows(problem, (0.0, 0.003), WINCH_ACCELERATIONS))
    write_csv(out / "rig_winch.csv", frame)
    write_csv(out / "rig_heuristic_winch.csv", heuristic)
    _plot_winch(frame, heuristic, out / "rig_winch.png")
    write_text(out / "rig_winch.md", _markdown(
        "The default problem with a winch of finite acceleration",
        [("OCP gain against a_max", frame),
         ("The heuristic with trapezoidal impulses", heuristic)],
        "python -m benchmarks.bench_rig --part winch"))
    return [{"case": "rig_winch", "tool": r["stage"], "size": 400, "wall_s": r["solve_s"],
             "iterations": r["iterations"],
             "result": f"a_max={r['max_acceleration']:g} gain={r['gain']:.6g} "
                       f"verified={r['verified']} time_ratio={r['time_ratio']:.2f}",
             "result_check": _tension_check(r["min_tension"])} for r in frame.to_dict("records")]


def where_taut(a_max: float = 10.0) -> dict:
    """Where the winch's optimum keeps the cable taut only through r'': on the default
    problem at ``a_max``, the least ``g cos theta + r omega^2`` (the ideal model's tension)
    on its re-simulation, how long it is negative, and the largest a = r'' there."""
    from ocp.winch import solve_winch

    problem, method = load_config(EXAMPLE_CONFIG)
    ideal = solve(problem, method)
    res = solve_winch(problem, a_max, method, start=(ideal.t, ideal.u))
    traj, g = res.trajectory, problem.pendulum.g
    without = g * np.cos(traj.theta) + traj.r * traj.omega**2
    which = np.clip(np.searchsorted(res.t, traj.t, side="right") - 1, 0, res.a.size - 1)
    below = without < 0
    return {"max_acceleration": a_max, "gain": res.resimulated_gain,
            "least_g_cos_plus_r_omega2": float(without.min()),
            "seconds_below_zero": float(below.mean() * problem.horizon.duration),
            "largest_a_there": float(res.a[which[below]].max()) if below.any() else math.nan,
            "max_abs_theta": float(np.abs(traj.theta).max())}


def _tension_check(least: float) -> str:
    verdict = "PASS" if least >= -1e-6 else "FAIL"
    return f"min_tension={least:.2g} ({verdict} >= -1e-6)"


def run(quick: bool = False, out: Path | None = None, part: str = "all") -> list[dict]:
    """Both parts (or one), written into ``out``; ``quick`` is accepted for
    :mod:`benchmarks.run` and runs the same cases (each part takes minutes)."""
    out = Path(out or OUT)
    out.mkdir(parents=True, exist_ok=True)
    rows = run_damping(out) if part in ("all", "damping") else []
    return rows + (run_winch(out) if part in ("all", "winch") else [])


def main() -> None:
    """Command line: ``--part`` and ``--out``."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=("all", "damping", "winch", "where-taut"),
                        default="all")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    if args.part == "where-taut":
        print(where_taut())
        return
    for row in run(out=args.out, part=args.part):
        print(row["result"], row["result_check"])


if __name__ == "__main__":
    main()
