"""Hold ``ocp.solve`` against the calibrated independent search (benchmarks/independent).

    python benchmarks/bench_independent.py search    # the independent search, every case
    python benchmarks/bench_independent.py reported  # ocp.solve on the same cases
    python benchmarks/bench_independent.py table     # merge: independent.csv, INDEPENDENT.md

The two runs are separate processes (the search imports neither ocp nor models); each
appends one row per case to its own CSV as it finishes, so a partial run keeps its rows.
The project's mesh is 40 intervals per small-angle swing at r(0) (at least 100).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from benchmarks.independent.family import default_case, family  # noqa: E402
from benchmarks.independent.problem import Case, swing_period  # noqa: E402

SEARCH_CSV = HERE / "independent_search.csv"
REPORTED_CSV = HERE / "independent_reported.csv"
TABLE_CSV = HERE / "independent.csv"
TABLE_MD = HERE / "INDEPENDENT.md"
CASE_KEYS = ("length", "theta", "duration", "pull", "let", "min_rate", "max_rate",
             "min_length", "max_length", "stroke")


def cases() -> list[Case]:
    """The default problem and the 12 seeded problems."""
    return [default_case(), *family(12)]


HELD_OUT = 6
"""Family members after the 12 (p13 to p18), run only when named: problems nobody tuned the
pipeline on."""


def held_out_cases() -> list[Case]:
    """The family's next :data:`HELD_OUT` members."""
    return family(12 + HELD_OUT)[12:]


def named_cases(names: list[str]) -> list[Case]:
    """The cases named (every one of :func:`cases` when none is); an unknown name is
    refused."""
    known = {case.name: case for case in [*cases(), *held_out_cases()]}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise SystemExit(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(known)}")
    return [known[n] for n in names] if names else cases()


def append_row(path: Path, row: dict) -> None:
    """Append ``row`` to the CSV at ``path`` (its header first when the file is new).

    A row with columns the file lacks rewrites the file with the wider header, the older
    rows' new cells empty, so the history stays in one file.
    """
    rows, fields = [], list(row)
    if path.exists():
        with path.open() as fh:
            reader = csv.DictReader(fh)
            rows = list(reader)
            fields = list(reader.fieldnames or []) + [k for k in row
                                                       if k not in (reader.fieldnames or [])]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows([*rows, row])


def run_search(names: list[str], settings) -> None:
    """The independent search on every case (or those named)."""
    from benchmarks.independent.search import search
    for case in named_cases(names):
        out = search(case, settings)
        chk = out.check
        append_row(SEARCH_CSV, {
            "problem": case.name, "independent": f"{out.gain:.6f}",
            "feasible": bool(chk and chk.feasible),
            "min_tension": f"{chk.min_tension:.3g}" if chk else "",
            "max_angle": f"{chk.max_angle:.4f}" if chk else "",
            "starts": out.starts, "ceiling_starts": settings.ceiling_starts,
            "hops": settings.hops, "hops_accepted": out.hops_accepted,
            "seed": case.seed, "search_time_s": f"{out.time_s:.1f}",
            "search_cpu_s": f"{out.cpu_s:.1f}", "polished": settings.polished,
            "distinct_mesh_optima": len({round(g, 3) for g in out.mesh_gains}),
            **provenance()})
        print(case.name, f"{out.gain:.5f}", f"{out.time_s:.0f} s", *out.log, sep="\n  ",
              flush=True)


def project_problem(case: Case):
    """The same case as an ``ocp.Problem`` and the project's mesh."""
    from ocp import Collocation, Horizon, Limits, Pendulum, Problem
    problem = Problem(
        Pendulum(g=case.g, length=case.length, theta=case.theta, omega=case.omega),
        Limits(pull_speed=case.pull, let_speed=case.let, min_descent_rate=case.min_rate,
               max_descent_rate=case.max_rate, min_length=case.min_length,
               max_length=case.max_length, stroke=case.stroke,
               min_tension=case.min_tension, max_angle=case.max_angle),
        Horizon(case.duration))
    swings = case.duration / swing_period(case.length, case.g)
    return problem, Collocation(intervals=max(100, round(40 * swings)))


def provenance() -> dict:
    """Where a row comes from: the commit of the code, the load average, the UTC date."""
    import datetime
    import os
    import subprocess
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE,
                                capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "ocp", "models",
                                "benchmarks/independent"],
                               cwd=HERE.parent, capture_output=True, text=True).stdout
        commit += "+dirty" if dirty.strip() else ""
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    return {"commit": commit, "load": f"{os.getloadavg()[0]:.1f}",
            "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M")}


def run_reported(names: list[str]) -> None:
    """``ocp.solve`` on every case (or those named)."""
    from ocp import solve
    for case in named_cases(names):
        problem, method = project_problem(case)
        t0, c0 = time.perf_counter(), time.process_time()
        try:
            res = solve(problem, method)
        except Exception as exc:  # a crash of the pipeline is a result of the benchmark
            append_row(REPORTED_CSV, {
                "problem": case.name, "reported": "nan", "success": False,
                "verified": False, "status": f"{type(exc).__name__}: {exc}",
                "intervals": method.intervals,
                "solve_time_s": f"{time.perf_counter() - t0:.1f}",
                "solve_cpu_s": f"{time.process_time() - c0:.1f}", "certificate": "",
                **provenance()})
            print(case.name, "raised", type(exc).__name__, exc, flush=True)
            continue
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        cert, cross = res.certificate, cross_check(case, res)
        append_row(REPORTED_CSV, {
            "problem": case.name, "reported": f"{res.resimulated_gain:.6f}",
            "success": res.success, "verified": res.verified, "status": res.status,
            "intervals": method.intervals, "solve_time_s": f"{elapsed:.1f}",
            "solve_cpu_s": f"{cpu:.1f}",
            "certificate": f"{getattr(cert, 'agreement', math.nan):.3f}" if cert else "",
            "search_check_gain": f"{cross.gain:.6f}", "search_check_feasible": cross.feasible,
            "search_check_reason": cross.reason, **provenance()})
        print(case.name, f"{res.resimulated_gain:.5f}", res.status, f"{elapsed:.0f} s",
              f"{cpu:.0f} s CPU", res.strategy, *print_runs(res), sep="\n  ", flush=True)


def cross_check(case: Case, res):
    """The reported control re-simulated by the search's own DOP853 check
    (:func:`benchmarks.independent.check.check_arcs`, no ocp or models code): a second
    verification of the pipeline's answer, by the checker of the independent side."""
    from benchmarks.independent.check import check_arcs
    return check_arcs(case, np.asarray(res.u, float), np.diff(np.asarray(res.t, float)))


def print_runs(res) -> list[str]:
    """The stage times and every IPOPT run of a solve, one line each (for the log)."""
    lines = [" ".join(f"{k} {v:.1f} s" for k, v in res.stage_times.items())]
    lines += [f"{run.stage:12s} {run.intervals:5d} {run.status:28s} {run.iterations:5d} it "
              f"gain {run.gain:.6g} swings {run.swings}  {run.label}" for run in res.starts]
    return lines


def _rows(path: Path) -> dict[str, list[dict]]:
    """Every row of a run's CSV, by problem, in the order they were made."""
    if not path.exists():
        return {}
    by_problem: dict[str, list[dict]] = {}
    with path.open() as fh:
        for row in csv.DictReader(fh):
            by_problem.setdefault(row["problem"], []).append(row)
    return by_problem


def _best_search(rows: list[dict]) -> dict:
    """The search row with the best feasible gain (each search is a lower bound on the
    optimum, so the best of them is the reference); the last row when none is feasible."""
    feasible = [r for r in rows if r["feasible"] == "True" and math.isfinite(
        float(r["independent"]))]
    return max(feasible, key=lambda r: float(r["independent"])) if feasible else rows[-1]


SEARCH_MISSED = 0.5
"""Gap, %, above which the table says the search missed: the pipeline's verified answer
then lies above the independent search's, which is no reference for that problem."""


def _note(gap: float, reported_row: dict) -> str:
    """A word on a row whose comparison says something beyond its gap."""
    if reported_row["verified"] != "True":
        return "the pipeline's answer is not verified"
    if gap < -SEARCH_MISSED:
        return "the pipeline misses the independent optimum"
    if gap > SEARCH_MISSED:
        return "above the search's best: the search missed"
    return ""


def _search_check(reported_row: dict) -> str:
    """The search's own DOP853 check of the reported control: its gain and 'feasible', or
    the bounds it breaks ('' for rows made before the check)."""
    gain = reported_row.get("search_check_gain", "")
    if not gain:
        return ""
    verdict = ("feasible" if reported_row["search_check_feasible"] == "True"
               else reported_row["search_check_reason"])
    return f"{float(gain):.6f} {verdict}"


def write_table() -> None:
    """Merge the two runs into independent.csv and INDEPENDENT.md: for each problem the
    last ``reported`` row (today's code) and the best feasible ``search`` row."""
    found, reported = _rows(SEARCH_CSV), _rows(REPORTED_CSV)
    rows = []
    for case in [*cases(), *held_out_cases()]:
        if case.name not in found or case.name not in reported:
            continue
        s, r = _best_search(found[case.name]), reported[case.name][-1]
        ind, rep = float(s["independent"]), float(r["reported"])
        gap = 100 * (rep - ind) / ind if math.isfinite(ind) and ind > 0 else math.nan
        desc = {k: getattr(case, k) for k in CASE_KEYS
                if getattr(case, k) != getattr(Case("x"), k)}
        rows.append({"problem": case.name,
                     "parameters": " ".join(f"{k}={v:g}" for k, v in desc.items()),
                     "reported": rep, "independent": ind, "gap_pct": round(gap, 4),
                     "solve_time_s": r["solve_time_s"], "solve_cpu_s": r.get("solve_cpu_s", ""),
                     "certificate": r["certificate"], "verified": r["verified"],
                     "status": r["status"],
                     "search_check": _search_check(r),
                     "note": _note(gap, r),
                     "reported_commit": r.get("commit", ""),
                     "reported_date": r.get("date", ""), "reported_load": r.get("load", ""),
                     "independent_feasible": s["feasible"],
                     "starts": s["starts"], "hops": s["hops"],
                     "polished": s.get("polished", ""), "seed": s["seed"],
                     "search_time_s": s["search_time_s"],
                     "search_cpu_s": s.get("search_cpu_s", ""),
                     "search_date": s.get("date", "")})
    if not rows:
        return
    with TABLE_CSV.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    head = list(rows[0])
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(str(row[k]) for k in head) + " |" for row in rows]
    TABLE_MD.write_text(TABLE_MD_HEAD + _provenance_text(rows) + "\n".join(lines) + "\n")


def _engine_of(commits: list[str]) -> str:
    """', whose ocp/ and models/ are those of <commit>': the last commit that changed the
    engine, named for the commits given ('' when git cannot say)."""
    import subprocess
    engines = set()
    for commit in commits:
        out = subprocess.run(["git", "log", "-1", "--format=%h", commit.split("+")[0], "--",
                              "ocp", "models"], cwd=HERE.parent, capture_output=True,
                             text=True)
        if out.returncode or not out.stdout.strip():
            return ""
        engines.add(out.stdout.strip() + ("+dirty" if "+dirty" in commit else ""))
    return f" (ocp/ and models/ as at {', '.join(sorted(engines))})"


def _provenance_text(rows: list[dict]) -> str:
    """Where the rows come from, said from the rows themselves."""
    commits = sorted({r["reported_commit"] or "before provenance was kept" for r in rows})
    dates = sorted(r["reported_date"] for r in rows if r["reported_date"])
    loads = [float(r["reported_load"]) for r in rows if r["reported_load"]]
    text = (f"`reported`: the last `... reported` row of each problem in "
            f"independent_reported.csv (its history in that file and in git), made by the "
            f"code at commit {', '.join(commits)}{_engine_of(commits)}")
    if dates:
        text += f", {dates[0]} to {dates[-1]} UTC"
    if loads:
        text += (f", on 2 cores (1-minute load average {min(loads):.1f}-{max(loads):.1f} at "
                 f"the end of each solve: `solve_time_s` is wall time, `solve_cpu_s` this "
                 f"process's CPU time, without that of the workers `ocp.forked` forks for the "
                 f"coarse multi-start on idle cores)")
    missed = [r["problem"] for r in rows if r["note"].endswith("the search missed")]
    text += (". `independent`: the best feasible `... search` row of each problem in "
             "independent_search.csv (rows without a `search_date` were made before the "
             "date was kept, by the search code of 915c012-c932fbe, 2026-12-18 04:00-07:30 "
             "UTC).")
    if missed:
        text += (f" On {', '.join(missed)} the pipeline's verified answer lies more than "
                 f"{SEARCH_MISSED} % above the search's best: the search missed the optimum "
                 f"there, so those rows meet the issue's bar (within 0.5 % or above) without "
                 f"testing whether the pipeline finds the best.")
    below = [r["problem"] for r in rows
             if r["note"] == "the pipeline misses the independent optimum"]
    if below:
        text += (f" On {', '.join(below)} the search's best lies more than {SEARCH_MISSED} % "
                 f"above the pipeline's verified answer: there the pipeline misses the "
                 f"optimum, and the row fails the issue's bar.")
    return textwrap.fill(text, width=90, break_on_hyphens=False) + "\n\n"


TABLE_MD_HEAD = """# ocp.solve against the calibrated independent search

Made by `python benchmarks/bench_independent.py search`, `... reported` and `... table`
(see benchmarks/independent/). gap = (reported - independent) / independent: negative
when the pipeline reports less than the independent search found. Both gains are
E(T)/E(0) re-simulated by DOP853 (the project's own verification, and the search's own
check with the cable taut, |theta| <= max_angle and every bound within 1e-6).
Parameters not listed have the default values (r0 10 m, theta0 0.2, pull 0.4, let 0.8,
T 60 s, min_length 1, max_length 100, descent >= 0, no budget). The project's mesh is 40
intervals per small-angle swing at r(0), at least 100. p13 and p14 are the family's next
two members (`family(14)`, drawn by the same seeded rule), held out: no one tuned the
pipeline or the search on them. `search_check` is the reported control re-simulated by
the search's own DOP853 check (benchmarks/independent/check.py), a second verification by
the independent side's code (empty for rows made before it was kept).

The search (benchmarks/independent, no ocp or models code): `starts` structured
closed-loop starts (length profiles tracked by a phase-locked bang-bang law with random
switch phases; windowed laws under a budget; for rows with `ceiling_starts`, that many
more whose law stops pumping at an amplitude just below pi/2 and lets the cable out near
the turning points, so that a large swing or a short cable keeps the cable taut) solved
by its own multiple-shooting NLP on 20 intervals per small-angle swing at r(0); `hops`
basin-hopping perturbations of the best (window shifts, smooth noise, a new length
profile near its r(t)); the best distinct two, and the best of each kind of start,
re-solved on 40 intervals per swing; the best `polished` of these polished by its own
switching-time NLP
(arcs cut at their turning points, 80 RK4 steps per swing), two rounds; then checked by
DOP853 (rtol 1e-11, turning points as events). Calibration: on the default problem it
reaches 78.639661 (14 starts, 6 hops, seed 0), against the project's 78.639757.
`search_cpu_s` is the search's CPU time; `search_time_s` its wall time on a machine
shared by several jobs (load average about 11 on 2 cores for the rows made before
`search_date` was kept).

"""


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("search", "reported", "table"))
    parser.add_argument("names", nargs="*", help="case names (default: all)")
    parser.add_argument("--starts", type=int, default=14)
    parser.add_argument("--ceiling-starts", type=int, default=7)
    parser.add_argument("--hops", type=int, default=6)
    parser.add_argument("--polished", type=int, default=2)
    parser.add_argument("--steps-per-swing", type=int, default=80)
    args = parser.parse_args(argv)
    if args.mode == "search":
        from benchmarks.independent.search import Settings
        run_search(args.names, Settings(starts=args.starts,
                                        ceiling_starts=args.ceiling_starts,
                                        hops=args.hops, carried=2,
                                        polished=args.polished,
                                        steps_per_swing=args.steps_per_swing))
    elif args.mode == "reported":
        run_reported(args.names)
    else:
        write_table()


if __name__ == "__main__":
    main()
