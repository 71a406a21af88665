"""``run_ocp.py animate``: the solved optimum and the paper's heuristic swinging side by side.

Reads ``--solution DIR`` (the folder ``run_ocp.py solve`` wrote): ``solution.csv`` (the
optimum) with its re-simulated gain from ``summary.json``, and, if present, the
``heuristic`` rows of ``comparison_trajectories.csv`` with its gain from
``comparison.csv``. Writes one animated GIF (matplotlib's Pillow writer; no ffmpeg
needed): the pendulum drawn to scale, the cable length changing, pull-in blue and let-out
red. Only the tables are read; positions between their rows are interpolated.
"""

from __future__ import annotations

import argparse
import json
import logging
from pathlib import Path

import pandas as pd

from models.checks import InputError, check_int_range, check_positive
from ocp.io import atomic_path

__all__ = ["add_parser", "run", "read_panels"]

log = logging.getLogger(__name__)

HEURISTIC = "heuristic"
COLUMNS = ("t", "theta", "r", "u")


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register the ``animate`` subcommand."""
    parser = subparsers.add_parser(
        "animate", help="animate a solved optimum beside the heuristic (GIF)",
        description="Draw the pendulum to scale swinging under the optimum of a solve folder "
        "and, beside it, under the paper's impulse heuristic (0.05, 0.95), and write an "
        "animated GIF (Pillow writer).")
    parser.add_argument("--solution", default="results/solve",
                        help="folder written by `solve` (default %(default)s)")
    parser.add_argument("--out", default="results/solve/swing.gif",
                        help="GIF to write (default %(default)s)")
    parser.add_argument("--frames", type=int, default=90,
                        help="frames over the whole horizon (default %(default)s)")
    parser.add_argument("--fps", type=float, default=15.0,
                        help="frames per second of playback (default %(default)s)")
    parser.add_argument("--dpi", type=int, default=80, help="resolution (default %(default)s)")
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
    comparison, summary = folder / "comparison.csv", folder / "summary.json"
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
    from ocp.figures.animation import SwingPanel

    folder = Path(folder)
    solution = folder / "solution.csv"
    if not solution.is_file():
        raise InputError(f"--solution: no solution.csv in {str(folder)!r} (run `solve` first)")
    gains = _gains(folder)
    panels = [SwingPanel(_title("OCP optimum", gains.get("optimum")),
                         _read(solution, "the optimum"))]
    curves = folder / "comparison_trajectories.csv"
    if curves.is_file():
        table = _read(curves, "the comparison")
        rows = table[table["forcing"] == HEURISTIC].reset_index(drop=True)
        if len(rows) >= 2:
            panels.append(SwingPanel(_title("heuristic (0.05, 0.95)", gains.get(HEURISTIC)),
                                     rows[list(COLUMNS)]))
    return panels


def _check_out(out: str) -> Path:
    path = Path(out)
    if path.suffix.lower() != ".gif":
        raise InputError(f"--out must name a .gif file, got {out!r}")
    if path.is_dir():
        raise InputError(f"--out must be a file, but {out!r} is a folder")
    return path


def run(args: argparse.Namespace) -> int:
    """Read the tables, animate, and write the GIF atomically; 0 on success."""
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from ocp.figures.animation import swing_animation

    out = _check_out(args.out)
    frames = check_int_range("--frames", args.frames, 2, 2000)
    fps = check_positive("--fps", args.fps)
    dpi = check_int_range("--dpi", args.dpi, 20, 300)
    panels = read_panels(args.solution)
    animation = swing_animation(panels, frames=frames, fps=fps, dpi=dpi,
                                title="Radially driven pendulum, to scale")
    logging.getLogger("matplotlib.animation").setLevel(logging.WARNING)  # its "using" line
    with atomic_path(out) as tmp:
        animation.save(tmp, writer=PillowWriter(fps=fps), dpi=dpi)
    plt.close(animation._fig)
    log.info("animate: %d frames of %d panel(s) -> %s (%.2f MB)", frames, len(panels), out,
             out.stat().st_size / 1e6)
    return 0
