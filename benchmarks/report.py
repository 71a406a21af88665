"""Tables, ratios, headline checks, regression comparison and figures of a benchmark run.

Everything here is computed from the rows of one run (keys ``COLUMNS``); nothing is typed
in by hand. Numbers that a table needs beyond wall time and iterations are read from the
``key=value`` tokens of a row's ``result`` (:func:`result_value`), e.g. ``gain=35.3``.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from study.io import save_figure

__all__ = ["COLUMNS", "REGRESSION", "OCP_HEADLINE_SIZE", "SPEEDUP_TARGET", "result_value",
           "result_text", "print_rows", "ratio_rows", "compare_rows", "markdown_table",
           "headline_lines", "check_lines", "mesh_table", "horizon_table", "global_table",
           "peer_table", "bench_markdown", "figures"]

COLUMNS = ("case", "tool", "size", "wall_s", "iterations", "result", "result_check")
REGRESSION = 0.20
"""A case is flagged when its wall time exceeds the previous one by more than this."""

OCP_HEADLINE_SIZE = 400
SPEEDUP_TARGET = 10.0
GAIN_RTOL = 1e-4
"""Gains within this relative gap count as equal (the verification tolerance)."""

OCP_CASE = "ocp_T60"
PROJECT_SOLVE = "poe-ocp solve (end to end)"
SPEED_TARGETS_S = {400: 2.0, 800: 5.0}
"""An earlier issue's wall-time targets for the OCP end to end on the benchmark problem, by
N, s, set before the global and switching-time stages existed (issue 15's target, on the
default problem, is a check row of bench_mesh)."""
EARLIER = "earlier target, set before the global and switching-time stages"
ROCKIT_DC = "rockit DirectCollocation radau 3"
SLOPE_TOOL = "scaling_mesh_one_start: time_per_iteration vs N"
CHECK_CASES = ("mesh_checks", "global_checks", "ocp_checks", "closed_loop_checks")
"""Cases whose rows are headline checks (one bullet each, verdict in result_check), in
the order shown."""
MESH_CASES = ("mesh_default", "mesh_budgeted", "mesh_rigid_rod")
MESH_SOLVE = "solve (mesh, then exact switches)"
MESH_REFINE = "refine (every arc's sub-mesh doubled)"
HORIZON_NEW, HORIZON_OLD = "scaling_horizon_solve", "scaling_horizon_old_strategy"
GLOBAL_PREFIX = "global_"
GLOBAL_SOLVE = "solve (reported)"
PEER_BEST = "ocp_peer_best"


def result_value(row: dict, key: str) -> float:
    """The number after ``key=`` in a row's ``result`` (NaN if absent)."""
    found = re.search(rf"(?:^|\s){re.escape(key)}=([-+]?(?:nan|inf)|[-+0-9.eE]+)",
                      str(row["result"]))
    return float(found.group(1)) if found else math.nan


def result_text(row: dict, key: str) -> str:
    """The text after ``key=`` in a row's ``result``: a quoted value without its quotes, else
    up to the next space ('' if absent)."""
    found = re.search(rf"(?:^|\s){re.escape(key)}=('[^']*'|\S+)", str(row["result"]))
    return found.group(1).strip("'") if found else ""


def print_rows(rows, case_width: int = 20, tool_width: int = 52) -> None:
    """Print each row of a run on one line as it comes (case, tool, size, wall time,
    result)."""
    for row in rows:
        print(f"{row['case']:{case_width}s} {row['tool'][:tool_width]:{tool_width}s} "
              f"N={row.get('size')!s:>5} {row['wall_s']:7.3g} s {row['result']}  "
              f"{row['result_check']}")


def _is_reference(tool: str) -> bool:
    return tool.startswith("poe-ocp") and "one start" not in tool and "subset" not in tool


def ratio_rows(rows: list[dict]) -> list[dict]:
    """For every (case, size) with a project row and other tools: ``ratio = other wall /
    project wall`` (> 1: the project is faster), with both gains where rows carry one."""
    frame = pd.DataFrame(rows, columns=list(COLUMNS))
    out = []
    for (case, size), group in frame.groupby(["case", "size"], sort=False):
        refs = group[group["tool"].map(_is_reference)]
        if refs.empty or not np.isfinite(float(refs["wall_s"].iloc[0])):
            continue
        ref = refs.iloc[0].to_dict()
        for other in group.to_dict("records"):
            if other["tool"] == ref["tool"]:
                continue
            out.append({"case": case, "size": size, "project": ref["tool"],
                        "project_s": float(ref["wall_s"]), "other": other["tool"],
                        "other_s": float(other["wall_s"]),
                        "ratio": float(other["wall_s"]) / float(ref["wall_s"]),
                        "project_gain": result_value(ref, "gain"),
                        "other_gain": result_value(other, "gain"),
                        "note": other["result_check"]})
    return out


def compare_rows(new: list[dict], old: list[dict],
                 threshold: float = REGRESSION) -> tuple[list[dict], int]:
    """Match two runs on (case, tool, size).

    Returns
    -------
    matched : list of dict
        case, tool, size, old_s, new_s, ``ratio = new / old`` and ``regression`` (True when
        ``ratio > 1 + threshold``), for rows timed in both runs.
    unmatched : int
        Rows of ``new`` with no timed match in ``old``.
    """
    def key(row: dict) -> tuple[str, str, int]:
        return (str(row["case"]), str(row["tool"]), int(row["size"]))

    previous = {key(r): float(r["wall_s"]) for r in old}
    matched, unmatched = [], 0
    for row in new:
        before, now = previous.get(key(row), math.nan), float(row["wall_s"])
        if not (math.isfinite(before) and math.isfinite(now) and before > 0):
            unmatched += 1
            continue
        matched.append({"case": row["case"], "tool": row["tool"], "size": row["size"],
                        "old_s": before, "new_s": now, "ratio": now / before,
                        "regression": now / before > 1 + threshold})
    return matched, unmatched


def _cell(value) -> str:
    if isinstance(value, (float, np.floating)):
        return "—" if not math.isfinite(value) else f"{value:.4g}"
    return str(value).replace("|", "\\|")


def markdown_table(rows: list[dict], columns=COLUMNS) -> str:
    """A GitHub-flavoured markdown table of ``rows`` (floats to 4 significant digits)."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(_cell(row.get(c, "")) for c in columns) + " |" for row in rows]
    return "\n".join(lines)


def _ocp_headline(rows: list[dict]) -> list[str]:
    ratios = [r for r in ratio_rows(rows) if r["case"] == OCP_CASE
              and r["size"] == OCP_HEADLINE_SIZE and r["other"] == ROCKIT_DC]
    if not ratios:
        return [f"- OCP at N = {OCP_HEADLINE_SIZE}: no project/rockit pair in this run."]
    r = ratios[0]
    fast = r["ratio"] >= SPEEDUP_TARGET
    as_good = r["project_gain"] >= r["other_gain"] * (1 - GAIN_RTOL)
    return [f"- OCP at N = {OCP_HEADLINE_SIZE}, end to end: poe-ocp {r['project_s']:.3g} s, "
            f"rockit collocation {r['other_s']:.3g} s: **{r['ratio']:.1f}x** "
            f"(target >= {SPEEDUP_TARGET:g}x: {'PASS' if fast else 'FAIL'}); re-simulated "
            f"gain poe-ocp {r['project_gain']:.5g} vs rockit {r['other_gain']:.5g} (target: "
            f"at least as high: {'PASS' if as_good else 'FAIL'}; {EARLIER})."]


def _speed_headline(rows: list[dict]) -> list[str]:
    lines = []
    for n, limit in SPEED_TARGETS_S.items():
        for r in rows:
            if r["case"] == OCP_CASE and r["tool"] == PROJECT_SOLVE and r["size"] == n:
                verdict = "PASS" if r["wall_s"] < limit else "FAIL"
                lines.append(f"- OCP at N = {n}, end to end (best optimum included): "
                             f"{r['wall_s']:.3g} s, re-simulated gain "
                             f"{result_value(r, 'gain'):.5g} (target < {limit:g} s: "
                             f"{verdict}; {EARLIER}).")
    return lines


def check_lines(rows: list[dict]) -> list[str]:
    """One bullet per row of the check cases (``CHECK_CASES``), the verdict in bold."""
    lines = []
    for case in CHECK_CASES:
        for r in rows:
            if r["case"] == case:
                lines.append(f"- {r['tool']}: {r['result']} (**{r['result_check']}**)")
    return lines


def _slope_headline(rows: list[dict]) -> list[str]:
    lines = []
    for row in rows:
        if row["case"] == "scaling_slope" and "time_per_iteration" in row["tool"]:
            marker = " (**the issue's check**)" if row["tool"] == SLOPE_TOOL else ""
            lines.append(f"- {row['tool']}: {row['result']} {row['result_check']}{marker}")
    return lines or ["- scaling: no slope rows in this run."]


def _map_headline(rows: list[dict]) -> list[str]:
    lines = []
    for r in ratio_rows(rows):
        if r["other"].startswith("physical limit"):
            lines.append(f"- {r['case']} (size {r['size']}): {r['project']} takes "
                         f"**{1 / r['ratio']:.3g}x** the {r['other']} ({r['project_s']:.4g} s "
                         f"vs {r['other_s']:.4g} s)")
        elif r["case"] != OCP_CASE:
            lines.append(f"- {r['case']} (size {r['size']}): {r['other']} / {r['project']} "
                         f"= **{r['ratio']:.3g}x** ({r['other_s']:.4g} s vs "
                         f"{r['project_s']:.4g} s)")
    return lines


def headline_lines(rows: list[dict]) -> list[str]:
    """The headline checks, each a markdown bullet computed from ``rows``."""
    return (check_lines(rows) + _ocp_headline(rows) + _speed_headline(rows)
            + _slope_headline(rows) + _map_headline(rows))


def _ocp_pivot(rows: list[dict]) -> str:
    picked = [r for r in rows if r["case"] == OCP_CASE]
    if not picked:
        return ""
    lines = ["| N | tool | wall_s | iterations | re-simulated gain | wall / poe-ocp solve "
             "| check |", "|---|---|---|---|---|---|---|"]
    ratios = {(r["size"], r["other"]): r["ratio"] for r in ratio_rows(picked)}
    order = {tool: i for i, tool in enumerate(dict.fromkeys(r["tool"] for r in picked))}
    for r in sorted(picked, key=lambda r: (r["size"], order[r["tool"]])):
        lines.append(f"| {r['size']} | {r['tool']} | {_cell(float(r['wall_s']))} | "
                     f"{_cell(float(r['iterations']))} | {_cell(result_value(r, 'gain'))} | "
                     f"{_cell(ratios.get((r['size'], r['tool']), math.nan))} | "
                     f"{_cell(r['result_check'])} |")
    return "\n".join(lines)


def _number(row: dict | None, key: str) -> float:
    return result_value(row, key) if row is not None else math.nan


def mesh_table(rows: list[dict]) -> str:
    """Issue 11's table: per problem and N, the mesh-only gain beside the polished gain,
    what refining the sub-meshes changes, the NLP's gap and each stage's time."""
    solves = [r for r in rows if r["case"] in MESH_CASES and r["tool"] == MESH_SOLVE]
    if not solves:
        return ""
    refined = {(r["case"], r["size"]): r for r in rows if r["tool"] == MESH_REFINE}
    lines = ["| problem | N | mesh gain | polished gain | polished / mesh - 1 | refined change "
             "| NLP gap | global s | mesh s | switching s | verify s | end to end s | arcs "
             "| structure |", "|" + "---|" * 14]
    for r in solves:
        fine = refined.get((r["case"], r["size"]))
        cells = [r["case"].removeprefix("mesh_").replace("_", " "), r["size"],
                 _number(r, "mesh"), _number(r, "gain"), _number(r, "polish_gain"),
                 _number(fine, "change"), _number(r, "nlp_gap"),
                 *[_number(r, f"{stage}_s") for stage in ("global", "mesh", "switching",
                                                          "verify")],
                 float(r["wall_s"]), result_text(r, "arcs"), result_text(r, "structure")]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def horizon_table(rows: list[dict]) -> str:
    """Issue 15's horizon benchmark: the new strategy beside the old, per horizon."""
    old = {r["size"]: r for r in rows if r["case"] == HORIZON_OLD}
    pairs = [(r, old[r["size"]]) for r in rows if r["case"] == HORIZON_NEW and r["size"] in old]
    if not pairs:
        return ""
    lines = ["| swings | T, s | N | new gain | new s | old gain | old s | gain new / old "
             "| time new / old |", "|" + "---|" * 9]
    for new, was in pairs:
        cells = [_number(new, "swings"), _number(new, "T"), new["size"], _number(new, "gain"),
                 float(new["wall_s"]), _number(was, "gain"), float(was["wall_s"]),
                 _number(new, "gain") / _number(was, "gain"),
                 float(new["wall_s"]) / float(was["wall_s"])]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def global_table(rows: list[dict]) -> str:
    """Issue 15's held-out problems: reported against the independent search."""
    solves = [r for r in rows if r["case"].startswith(GLOBAL_PREFIX)
              and r["tool"] == GLOBAL_SOLVE]
    if not solves:
        return ""
    others = {r["case"]: r for r in rows if r["case"].startswith(GLOBAL_PREFIX)
              and r["tool"].startswith("independent search")}
    keys = ("r0", "theta0", "T", "pull", "let", "descent_rate", "stroke")
    lines = ["| problem | " + " | ".join(keys) + " | reported | independent | gap | solve s "
             "| search s | landscape | distinct optima |", "|" + "---|" * (len(keys) + 8)]
    for r in solves:
        other = others.get(r["case"])
        reported, best = _number(r, "gain"), _number(other, "gain")
        cells = [r["case"].removeprefix(GLOBAL_PREFIX).replace("_", " "),
                 *[_number(r, k) for k in keys], reported, best,
                 f"{reported / best - 1:+.2%}" if math.isfinite(best) else "—",
                 float(r["wall_s"]), float(other["wall_s"]) if other else math.nan,
                 result_text(r, "landscape"), result_text(r, "distinct")]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


def peer_table(rows: list[dict]) -> str:
    """Issue 15's peers, each from every start of the project: the best gain among the
    controls that satisfy every constraint when re-simulated, and the best at any violation.
    The project's row: its reported gain, and its mesh stage's solution in the second pair
    of columns."""
    picked = [r for r in rows if r["case"] == PEER_BEST]
    if not picked:
        return ""
    lines = ["| tool | N | best feasible gain | from | best gain, constraints ignored "
             "| its violation | from | feasible | converged | wall s | note |",
             "|" + "---|" * 11]
    for r in picked:
        project = "any_gain=" not in str(r["result"])
        cells = [r["tool"], r["size"], _number(r, "gain"),
                 "exact switches" if project else result_text(r, "start") or "—",
                 _number(r, "mesh" if project else "any_gain"),
                 _number(r, "mesh_violation" if project else "any_violation"),
                 "mesh stage" if project else result_text(r, "any_start") or "—",
                 result_text(r, "feasible") or "—", result_text(r, "converged") or "—",
                 float(r["wall_s"]), r["result_check"]]
        lines.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return "\n".join(lines)


INDEPENDENT_CSV = Path(__file__).resolve().parent / "independent.csv"
"""Issue 20's table: ``ocp.solve`` against the calibrated independent search (made by
``benchmarks/bench_independent.py``)."""
HORIZON_CSV = Path(__file__).resolve().parent / "horizon.csv"
"""Issue 20's horizon rows (made by ``benchmarks/bench_horizon.py``)."""
ISSUE20_BEGIN, ISSUE20_END = "<!-- issue 20: begin -->", "<!-- issue 20: end -->"
INDEPENDENT_COLUMNS = ("problem", "parameters", "reported", "independent", "gap_pct",
                       "solve_time_s", "certificate", "verified", "starts", "hops", "seed")


def independent_table(path: Path = INDEPENDENT_CSV) -> str:
    """The reported optimum of every seeded problem against the independent search."""
    if not path.is_file():
        return ""
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    return markdown_table(frame[list(INDEPENDENT_COLUMNS)].to_dict("records"),
                          INDEPENDENT_COLUMNS)


SPEED_CSV = Path(__file__).resolve().parent / "speed.csv"
"""Issue 20's rows at N = 400 (``python benchmarks/bench_speed.py``)."""
SPEED_COLUMNS = ("code", "commit", "date", "problem", "intervals", "gain", "verified",
                 "best_wall_s", "cpu_s", "all_wall_s", "global_s", "mesh_s", "switching_s",
                 "verify_s", "iterations", "load")


def speed_table(path: Path = SPEED_CSV) -> str:
    """The speed rows at N = 400, each commit's last per problem."""
    if not path.is_file():
        return ""
    frame = pd.read_csv(path, dtype=str).fillna("")
    frame = frame.drop_duplicates(["code", "commit", "problem"], keep="last")
    return markdown_table(frame.to_dict("records"),
                          tuple(c for c in SPEED_COLUMNS if c in frame))


def horizon_rows_table(path: Path = HORIZON_CSV) -> str:
    """The horizon rows, each tree's last run per horizon, with time(40)/time(10)."""
    if not path.is_file():
        return ""
    frame = pd.read_csv(path, dtype=str)
    if "commit" not in frame:
        frame["commit"] = ""
    frame["commit"] = frame["commit"].fillna("")  # rows from before the column: blank
    frame = frame.drop_duplicates(["code", "commit", "swings"], keep="last")
    frame = frame.assign(order=frame.swings.astype(int)).sort_values(["code", "commit",
                                                                       "order"])
    columns = tuple(c for c in frame.columns if c != "order")
    lines = [markdown_table(frame.fillna("").to_dict("records"), columns), ""]
    for (code, commit), part in frame.groupby(["code", "commit"], sort=False):
        wall = dict(zip(part.order, part.wall_s.astype(float), strict=True))
        if 10 in wall and 40 in wall:
            lines.append(f"- {code}{' at ' + commit if commit else ''}: time(40) / time(10) "
                         f"= {wall[40] / wall[10]:.2f} (40 swings {wall[40]:.1f} s)")
    return "\n".join(lines)


def issue20_sections() -> list[str]:
    """Issue 20's sections of BENCH.md, between their markers."""
    parts = [ISSUE20_BEGIN]
    for title, table, note in (
            ("The reported optimum against the calibrated independent search (issue 20)",
             independent_table(), "From `benchmarks/independent.csv` (see "
             "`benchmarks/INDEPENDENT.md` for the search and each column); gap_pct = "
             "(reported - independent) / independent, in %."),
            ("End to end at N = 400 (issue 20)", speed_table(),
             "From `benchmarks/speed.csv` (`python benchmarks/bench_speed.py`): after one "
             "warm-up solve, the best of 3 solves; wall and CPU seconds, the load average "
             "before them."),
            ("Horizon, end to end (issue 20)", horizon_rows_table(),
             "From `benchmarks/horizon.csv` (`python benchmarks/bench_horizon.py SWINGS`, "
             "N = 40 per swing); `code` is the tree whose ocp ran: rows of two trees were "
             "run back to back, on a machine shared with other jobs.")):
        if table:
            parts += [f"## {title}", "", note, "", table, ""]
    return [*parts, ISSUE20_END]


def _splice(bench_md: Path, begin: str, end: str, block: str) -> None:
    """Put ``block`` into an existing BENCH.md between ``begin`` and ``end`` (replacing an
    earlier copy, else before its first issue table)."""
    text = bench_md.read_text()
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        text = head + block + rest.split(end, 1)[1].lstrip("\n")
    else:
        anchor = "## Mesh independence"
        at = text.find(anchor)
        text = text + "\n" + block if at < 0 else text[:at] + block + "\n" + text[at:]
    bench_md.write_text(text)


def splice_issue20(bench_md: Path) -> None:
    """Put :func:`issue20_sections` into an existing BENCH.md."""
    _splice(bench_md, ISSUE20_BEGIN, ISSUE20_END, "\n".join(issue20_sections()) + "\n")


WINCH_TIMING_CSV = Path(__file__).resolve().parents[1] / "results" / "bench" / \
    "rig_winch_timing.csv"
"""Issue 21's timing rows (``python -m benchmarks.bench_rig --part timing``)."""
ISSUE21_BEGIN, ISSUE21_END = "<!-- issue 21: begin -->", "<!-- issue 21: end -->"
WINCH_TIMING_COLUMNS = ("max_acceleration", "intervals", "ideal_gain", "ideal_wall_s",
                        "ideal_cpu_s", "winch_gain", "winch_verified", "winch_wall_s",
                        "winch_cpu_s", "wall_ratio", "cpu_ratio", "load")


def issue21_sections(path: Path = WINCH_TIMING_CSV) -> list[str]:
    """Issue 21's section of BENCH.md: the solve with a finite a_max against the ideal one."""
    parts = [ISSUE21_BEGIN]
    if path.is_file():
        frame = pd.read_csv(path).round(4).astype(str)
        parts += ["## A winch of finite acceleration against the ideal winch (issue 21)", "",
                  "From `results/bench/rig_winch_timing.csv` (`python -m benchmarks.bench_rig "
                  "--part timing`): on the default problem at N = 400, `ocp.solve` with the "
                  "ideal winch and with `limits.max_acceleration` = a_max (its ideal start, "
                  "then the winch's stage), back to back; CPU seconds are the process's "
                  "(`time.process_time`), `load` the 1-minute load average before the pair.",
                  "", markdown_table(frame.to_dict("records"), WINCH_TIMING_COLUMNS), ""]
    return [*parts, ISSUE21_END]


def splice_issue21(bench_md: Path) -> None:
    """Put :func:`issue21_sections` into an existing BENCH.md."""
    _splice(bench_md, ISSUE21_BEGIN, ISSUE21_END, "\n".join(issue21_sections()) + "\n")


def _sections(rows: list[dict]) -> list[str]:
    """The issue tables, each with its heading, where the run has their rows."""
    parts = []
    for title, table, note in (
            ("Mesh independence and stage times (issues 11 and 15)", mesh_table(rows),
             "Single runs. The speed checks above take the best of 3 repeats of the default "
             "problem at N = 400, because the machine is shared."),
            ("Horizon: the new strategy beside the old one (issue 15)", horizon_table(rows),
             "Old: `solve(problem, method, programme=None, switching=None)` (structured "
             "starts on a coarse mesh, the best carried to the final mesh, the mesh solution "
             "reported). Speeds scaled as in the horizon sweep."),
            ("The reported optimum against an independent search (issue 15)",
             global_table(rows), "Held-out problems drawn (seeded) from the family in "
             "`benchmarks/bench_global.py`; gains re-simulated."),
            ("The project's optimum against its peers, from every start (issue 15)",
             peer_table(rows), "Each peer from each of the project's starts, with their "
             "simulated states. Feasible: the re-simulated control satisfies every "
             "constraint on the dense trajectory to 1e-6 (a mesh solution holds the taut "
             "cable at its collocation points only, and may break it between them).")):
        if table:
            parts += [f"## {title}", "", note, "", table, ""]
    return parts


def bench_markdown(results: dict[str, list[dict]], machine: dict[str, str],
                   notes: list[str], images: list[str]) -> str:
    """The text of BENCH.md for one run: ``results`` maps module name to its rows."""
    rows = [row for module_rows in results.values() for row in module_rows]
    parts = ["# Benchmarks, side by side", "",
             "Generated by `python benchmarks/run.py`; every number and ratio below comes "
             "from the rows of this one run on this machine (see `bench.csv`). Timings on a "
             "shared machine are noisy: compare ratios, not absolute times.", "",
             "## Machine", ""]
    parts += [f"- {key}: {value}" for key, value in machine.items()]
    parts += ["", "## Headline checks", "", *headline_lines(rows), ""]
    if notes:
        parts += ["## Notes", "", *[f"- {note}" for note in notes], ""]
    parts += [*issue20_sections(), "", *issue21_sections(), ""]
    parts += _sections(rows)
    pivot = _ocp_pivot(rows)
    if pivot:
        parts += ["## OCP: the same problem, every tool", "", pivot, ""]
    ratios = ratio_rows(rows)
    if ratios:
        parts += ["## Ratios (other tool / poe-ocp wall time, same case and size)", "",
                  markdown_table(ratios, ("case", "size", "other", "other_s", "project_s",
                                          "ratio", "note")), ""]
    parts += [f"![{Path(image).stem}]({image})" for image in images] + [""]
    for name, module_rows in results.items():
        parts += [f"## `{name}`", "", markdown_table(module_rows), ""]
    return "\n".join(parts)


def _loglog(axis, rows: list[dict], case: str, quantity: str, label_by: str) -> None:
    groups: dict[str, list[tuple[float, float]]] = {}
    for r in rows:
        if r["case"] != case:
            continue
        wall, iters = float(r["wall_s"]), float(r["iterations"])
        value = {"wall_s": wall, "iterations": iters,
                 "per_iteration": wall / iters if iters > 0 else math.nan}[quantity]
        if math.isfinite(value) and value > 0:
            groups.setdefault(r[label_by], []).append((float(r["size"]), value))
    for label, points in groups.items():
        n, value = np.array(sorted(points)).T
        axis.loglog(n, value, "o-", label=label)
    axis.grid(True, which="both", alpha=0.3)


def _linear_guide(axis) -> None:
    """A dashed line proportional to N through the lowest first point of the axis."""
    lines = [line for line in axis.get_lines() if len(line.get_xdata())]
    if not lines:
        return
    n0 = min(float(line.get_xdata()[0]) for line in lines)
    y0 = min(float(line.get_ydata()[0]) for line in lines if line.get_xdata()[0] == n0)
    n1 = max(float(line.get_xdata()[-1]) for line in lines)
    axis.loglog([n0, n1], [y0, y0 * n1 / n0], "k--", lw=1, label="∝ N")


def figures(rows: list[dict], out: Path) -> list[str]:
    """Write the log-log figures into ``out``; return their file names."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    if any(r["case"] == OCP_CASE for r in rows):
        fig, axes = plt.subplots(1, 2, figsize=(12, 4.6), layout="constrained")
        _loglog(axes[0], rows, OCP_CASE, "wall_s", "tool")
        _loglog(axes[1], rows, OCP_CASE, "iterations", "tool")
        _linear_guide(axes[0])
        axes[0].set(xlabel="intervals N", ylabel="wall time, s", title="OCP, T = 60 s")
        axes[1].set(xlabel="intervals N", ylabel="IPOPT iterations", title="iterations")
        axes[0].legend(fontsize=7)
        save_figure(out / "bench_ocp_time.png", fig)
        names.append("bench_ocp_time.png")
    cases = [c for c in ("scaling_mesh_one_start", "scaling_mesh_solve",
                         "scaling_horizon_one_start", "scaling_horizon_solve")
             if any(r["case"] == c for r in rows)]
    if cases:
        fig, axes = plt.subplots(1, 3, figsize=(15, 4.6), layout="constrained")
        for case in cases:
            for axis, quantity in zip(axes, ("wall_s", "iterations", "per_iteration"),
                                      strict=True):
                _loglog(axis, [dict(r, label=case) for r in rows], case, quantity, "label")
        _linear_guide(axes[2])
        for axis, label in zip(axes, ("wall time, s", "IPOPT iterations",
                                      "time per IPOPT iteration, s"), strict=True):
            axis.set(xlabel="intervals N", ylabel=label)
        axes[0].set_title("poe-ocp: T = 60 s (mesh) and 5-40 swings (horizon)")
        axes[0].legend(fontsize=7)
        axes[2].legend(fontsize=7)
        save_figure(out / "bench_scaling.png", fig)
        names.append("bench_scaling.png")
    return names
