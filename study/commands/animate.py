"""``run_ocp.py animate``: the solved optimum and the paper's heuristic swinging side by side.

Reads ``--solution DIR`` (the folder ``run_ocp.py solve`` wrote): ``solution.csv`` (the
optimum) with its re-simulated gain from ``summary.json``, and, if present, the
``heuristic`` rows of ``comparison_trajectories.csv`` with its gain from
``comparison.csv``. Writes into ``--out`` (default ``results/animate``):

- ``swing.gif``: one animated GIF (matplotlib's Pillow writer; no ffmpeg needed), the
  pendulum drawn to scale, the cable length changing, pull-in blue and let-out red;
- ``animate_config.json``: the solve folder read, the panels and their gains, frames, fps,
  dpi; ``animate_timing.json``: the wall time.

Only the tables are read; positions between their rows are interpolated. Every option and
the solve folder's tables are checked before any frame is drawn (:func:`check`); the folder
is written whole and swapped in (:mod:`study.folders`). An interrupt waits for the frame
being drawn (matplotlib's renderer would report it as an error).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from models.checks import InputError, check_int_range, check_positive
from study.commands import HELP
from study.folders import ResultFolder, check_out_dir
from study.io import atomic_path, signals_deferred, split_timings, write_json
from study.schema import COMPARISON, COMPARISON_TRAJECTORIES, SOLUTION, SUMMARY

__all__ = ["add_parser", "check", "run", "read_panels", "AnimationPlan", "GIF"]

log = logging.getLogger(__name__)

SIGNATURE = ("animate_config.json",)
GIF = "swing.gif"
"""The animation's file name in the result folder."""

HEURISTIC = "heuristic"
COLUMNS = ("t", "theta", "r", "u")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``animate`` subcommand."""
    parser = subparsers.add_parser(
        "animate", help=HELP["animate"],
        description="Draw the pendulum to scale swinging under the optimum of a solve folder "
        "and, beside it, under the paper's impulse heuristic (0.05, 0.95), and write an "
        "animated GIF (Pillow writer).")
    parser.add_argument("--solution", default="results/solve",
                        help="folder written by `solve`")
    parser.add_argument("--out", default="results/animate",
                        help=f"output folder (the GIF is {GIF} in it)")
    parser.add_argument("--frames", type=int, default=90,
                        help="frames over the whole horizon (2 to 2000)")
    parser.add_argument("--fps", type=float, default=15.0,
                        help="frames per second of playback")
    parser.add_argument("--dpi", type=int, default=80, help="resolution (20 to 300)")
    return parser


def _read(path: Path, what: str) -> pd.DataFrame:
    try:
        table = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"--solution: cannot read {what} {str(path)!r}: {exc}") from None
    missing = [c for c in COLUMNS if c not in table.columns]
    if missing or len(table) < 2:
        raise InputError(f"--solution: {str(path)!r} needs columns {', '.join(COLUMNS)} and "
                         f"two rows at least (missing: {', '.join(missing) or 'rows'})")
    return table


def _gains(folder: Path) -> dict[str, float]:
    """Re-simulated E(T)/E(0): the optimum's (summary.json) and the comparison's forcings."""
    gains = {}
    comparison, summary = folder / COMPARISON, folder / SUMMARY
    if comparison.is_file():
        table = pd.read_csv(comparison)
        gains.update(zip(table["forcing"], table["gain"], strict=True))
    if summary.is_file():
        gains["optimum"] = json.loads(summary.read_text()).get("resimulated_gain")
    return gains


def _title(name: str, gain) -> str:
    return f"{name}: E(T)/E(0) = {gain:.3g}" if isinstance(gain, (int, float)) else name


def read_panels(folder: str | Path) -> list:
    """The panels to animate from a solve folder: the optimum, then the heuristic if its
    trajectory is in comparison_trajectories.csv."""
    from study.figures.animation import SwingPanel

    folder = Path(folder)
    solution = folder / SOLUTION
    if not solution.is_file():
        raise InputError(f"--solution: no solution.csv in {str(folder)!r} (run `solve` first)")
    gains = _gains(folder)
    panels = [SwingPanel(_title("OCP optimum", gains.get("optimum")),
                         _read(solution, "the optimum"))]
    curves = folder / COMPARISON_TRAJECTORIES
    if curves.is_file():
        table = _read(curves, "the comparison")
        rows = table[table["forcing"] == HEURISTIC].reset_index(drop=True)
        if len(rows) >= 2:
            panels.append(SwingPanel(_title("heuristic (0.05, 0.95)", gains.get(HEURISTIC)),
                                     rows[list(COLUMNS)]))
    return panels


@dataclass(frozen=True)
class AnimationPlan:
    """What :func:`check` found: the checked options and the panels (None: the solve
    folder is still to be written by an earlier part of ``all``)."""

    frames: int
    fps: float
    dpi: int
    panels: list | None


def check(args: argparse.Namespace, *, solution_pending: bool = False) -> AnimationPlan:
    """Every check before any work: the options, the output folder and, unless
    ``solution_pending`` (``all`` runs ``solve`` first), the solve folder's tables."""
    frames = check_int_range("--frames", args.frames, 2, 2000)
    fps = check_positive("--fps", args.fps)
    dpi = check_int_range("--dpi", args.dpi, 20, 300)
    if Path(args.out).suffix.lower() == ".gif":
        raise InputError(f"--out names the output folder (the GIF is {GIF} in it), got "
                         f"{args.out!r}")
    check_out_dir(args.out, "animate", signature=SIGNATURE)
    panels = None if solution_pending else read_panels(args.solution)
    return AnimationPlan(frames, fps, dpi, panels)


class _Interrupted(KeyboardInterrupt):
    """Stops the writer between two frames; the held-back signal is delivered just after."""


def _save(animation, path: Path, plan: AnimationPlan) -> None:
    """Write the GIF, holding SIGINT/SIGTERM back while a frame is drawn and acting on them
    between frames, then free the figure."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    def between_frames(frame: int, total: int) -> None:
        if caught:
            raise _Interrupted()

    try:
        with atomic_path(path) as tmp, signals_deferred() as caught:
            animation.save(tmp, writer=PillowWriter(fps=plan.fps), dpi=plan.dpi,
                           progress_callback=between_frames)
    finally:
        with signals_deferred():
            plt.close(animation._fig)


def run(args: argparse.Namespace) -> int:
    """Read the tables, animate, and write the result folder whole; 0 on success."""
    from study.figures.animation import swing_animation

    plan = check(args)
    started = time.perf_counter()
    animation = swing_animation(plan.panels, frames=plan.frames, fps=plan.fps, dpi=plan.dpi,
                                title="Radially driven pendulum, to scale")
    logging.getLogger("matplotlib.animation").setLevel(logging.WARNING)  # its "using" line
    with ResultFolder(args.out, "animate", signature=SIGNATURE) as folder:
        _save(animation, folder.path / GIF, plan)
        config, timing = split_timings({
            "solution": str(args.solution), "panels": [p.title for p in plan.panels],
            "frames": plan.frames, "fps": plan.fps, "dpi": plan.dpi,
            "render_time_s": time.perf_counter() - started})
        write_json(folder.path / "animate_config.json", config)
        write_json(folder.path / "animate_timing.json", timing)
        size = (folder.path / GIF).stat().st_size
    log.info("animate: %d frames of %d panel(s) -> %s (%.2f MB)", plan.frames,
             len(plan.panels), Path(args.out) / GIF, size / 1e6)
    return 0
