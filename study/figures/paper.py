"""Figures of the paper's scenarios (figs. 2-8). They read the frames of
:mod:`models.paper` and never compute physics; each returns a matplotlib Figure with the
setup caption (initial state, step) written on it. Saving is the command's job."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm
from matplotlib.figure import Figure

__all__ = [
    "uniform_lengthening_figure",
    "uniform_horizontal_figure",
    "extended_period_figure",
    "impulse_period_figure",
    "impulse_runs_figure",
    "energy_map_figure",
    "extended_path_figure",
    "over_the_top_figure",
]

_PULL_COLOUR, _LET_COLOUR = "tab:blue", "tab:red"


def _new_figure(rows: int, cols: int = 1, height: float = 2.4, **kwargs):
    figure, axes = plt.subplots(rows, cols, figsize=(8.0, 0.8 + height * rows),
                                squeeze=False, **kwargs)
    return figure, axes.ravel()


def _finish(figure: Figure, title: str, caption: str) -> Figure:
    figure.suptitle(title)
    figure.text(0.01, 0.005, caption, fontsize=8, ha="left", va="bottom", color="0.3")
    figure.tight_layout(rect=(0, 0.03, 1, 1))
    return figure


def uniform_lengthening_figure(frame: pd.DataFrame, caption: str) -> Figure:
    """Figs. 2-3: angle and cable length under uniform lengthening, from ``uniform.csv``."""
    figure, (top, bottom) = _new_figure(2, sharex=True)
    top.plot(frame["t"], frame["theta"], lw=0.7)
    top.set_ylabel("θ (rad)")
    bottom.plot(frame["t"], frame["r"], color="tab:green")
    bottom.set_ylabel("r (m)")
    bottom.set_xlabel("t (s)")
    return _finish(figure, "Uniform lengthening: the angular amplitude falls", caption)


def uniform_horizontal_figure(frame: pd.DataFrame, caption: str) -> Figure:
    """Fig. 4: horizontal position x = r sin θ and the path of the mass."""
    figure, (top, bottom) = _new_figure(2)
    top.plot(frame["t"], frame["x"], lw=0.7)
    top.set_xlabel("t (s)")
    top.set_ylabel("x (m)")
    bottom.plot(frame["x"], frame["y"], lw=0.4)
    bottom.set_xlabel("x (m)")
    bottom.set_ylabel("y (m)")
    bottom.set_aspect("equal", adjustable="datalim")
    return _finish(figure, "Uniform lengthening: the horizontal amplitude grows slightly",
                   caption)


def extended_period_figure(frame: pd.DataFrame, caption: str) -> Figure:
    """The extended uniform-lengthening run: θ(t), x(t) and r(t)."""
    figure, axes = _new_figure(3, sharex=True, height=2.0)
    for axis, column, label in zip(axes, ("theta", "x", "r"), ("θ (rad)", "x (m)", "r (m)"),
                                   strict=True):
        axis.plot(frame["t"], frame[column], lw=0.5)
        axis.set_ylabel(label)
    axes[-1].set_xlabel("t (s)")
    span = frame["t"].iloc[-1] - frame["t"].iloc[0]
    return _finish(figure, f"Uniform lengthening over an extended period ({span:g} s)", caption)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, stop) where ``mask`` is true."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def _shade_impulses(axis, frame: pd.DataFrame) -> None:
    t = frame["t"].to_numpy()
    u = frame["u"].to_numpy()
    for mask, colour in ((u < 0, _PULL_COLOUR), (u > 0, _LET_COLOUR)):
        for start, stop in _runs(mask):
            axis.axvspan(t[start], t[min(stop, t.size - 1)], color=colour, alpha=0.2, lw=0)


def impulse_period_figure(period: pd.DataFrame, events: pd.DataFrame, pair,
                          caption: str) -> Figure:
    """Fig. 6: θ, r and r' over one period; impulses shaded (pull blue, let red), events
    dotted (bottom crossings grey, turning points black)."""
    figure, axes = _new_figure(3, sharex=True, height=2.0)
    for axis, column, label in zip(axes, ("theta", "r", "u"), ("θ (rad)", "r (m)", "r' (m/s)"),
                                   strict=True):
        axis.plot(period["t"], period[column], lw=1.0, color="k")
        axis.set_ylabel(label)
        _shade_impulses(axis, period)
        for kind, t in zip(events["kind"], events["t"], strict=True):
            axis.axvline(t, ls=":", lw=0.8, color="0.5" if kind == "bottom" else "k")
    axes[-1].set_xlabel("t (s)")
    title = (f"One period of the impulse heuristic, p_pull = {pair[0]:g}, p_let = {pair[1]:g}"
             "\n(blue: pull-in, red: let-out; dotted: bottom crossings and turning points)")
    return _finish(figure, title, caption)


def impulse_runs_figure(runs: pd.DataFrame, uniform: pd.DataFrame, caption: str) -> Figure:
    """Fig. 7: θ(t) of each (p_pull, p_let) run against uniform lengthening at their mean
    rate (grey)."""
    pairs = list(runs.groupby(["p_pull", "p_let"], sort=False))
    cols = 2 if len(pairs) > 1 else 1
    rows = int(np.ceil(len(pairs) / cols))
    figure, axes = _new_figure(rows, cols, height=2.4, sharex=True, sharey=True)
    rate = uniform.attrs.get("rate", float("nan"))
    for axis, ((p_pull, p_let), run) in zip(axes, pairs, strict=False):
        axis.plot(uniform["t"], uniform["theta"], lw=0.4, color="0.6",
                  label=f"uniform, r' = {rate:.4g} m/s")
        axis.plot(run["t"], run["theta"], lw=0.4, color="tab:blue", label="impulses")
        axis.set_title(f"p_pull = {p_pull:g}, p_let = {p_let:g}", fontsize=10)
        axis.set_ylabel("θ (rad)")
        axis.set_xlabel("t (s)")
    axes[0].legend(loc="upper right", fontsize=7)
    for axis in axes[len(pairs):]:
        axis.set_visible(False)
    return _finish(figure, "Impulse heuristic against uniform lengthening", caption)


def energy_map_figure(frame: pd.DataFrame, horizon: float, caption: str) -> Figure:
    """Fig. 8: E(T)/E(0) over (p_pull, p_let), logarithmic colours; the best cell marked."""
    table = frame.pivot(index="p_let", columns="p_pull", values="energy_ratio")
    figure, (axis,) = _new_figure(1, height=5.2)
    mesh = axis.pcolormesh(table.columns, table.index, table.to_numpy(), shading="nearest",
                           norm=LogNorm(), cmap="viridis")
    best = frame.loc[frame["energy_ratio"].idxmax()]
    axis.plot(best["p_pull"], best["p_let"], marker="*", ms=14, color="white", mec="k",
              label=f"max {best['energy_ratio']:.3g} at ({best['p_pull']:g}, {best['p_let']:g})")
    axis.legend(loc="lower left", fontsize=8)
    axis.set_xlabel("p_pull (phase of the pull-in impulse: 0 bottom, 1 extreme)")
    axis.set_ylabel("p_let (phase of the let-out impulse)")
    axis.set_aspect("equal")
    figure.colorbar(mesh, ax=axis, label=f"E({horizon:g} s) / E(0)")
    return _finish(figure, f"Energy gain after {horizon:g} s ({len(table.columns)} x "
                           f"{len(table.index)} phases)", caption)


def extended_path_figure(frame: pd.DataFrame, caption: str) -> Figure:
    """Fig. 4 for the extended run: the path (x, y) of the mass as the cable lengthens."""
    figure, (axis,) = _new_figure(1, height=6.0)
    points = axis.scatter(frame["x"], frame["y"], c=frame["t"], s=0.3, cmap="viridis",
                          rasterized=True)
    axis.plot(0.0, 0.0, "k+", ms=10)
    axis.set_xlabel("x = r sin θ (m)")
    axis.set_ylabel("y = −r cos θ (m)")
    axis.set_aspect("equal", adjustable="datalim")
    figure.colorbar(points, ax=axis, label="t (s)")
    span = frame["t"].iloc[-1] - frame["t"].iloc[0]
    return _finish(figure, f"Path of the mass over the extended run ({span:g} s, r from "
                   f"{frame['r'].iloc[0]:g} to {frame['r'].iloc[-1]:.4g} m; pivot +)", caption)


def over_the_top_figure(runs: pd.DataFrame, summary: pd.DataFrame, caption: str) -> Figure:
    """The over-the-top runs: θ(t) in turns, E/(2 g r) with its first crossing of 1, and
    the path of the mass, from ``over_the_top.csv`` and ``over_the_top_summary.csv``."""
    labels = list(summary["run"])
    figure, axes = plt.subplots(2, len(labels), figsize=(4.6 * len(labels), 8.0),
                                squeeze=False)
    for col, label in enumerate(labels):
        run = runs[runs["run"] == label]
        row = summary[summary["run"] == label].iloc[0]
        top, bottom = axes[0, col], axes[1, col]
        top.plot(run["t"], run["energy_to_top"], lw=0.6, color="tab:blue")
        top.axhline(1.0, color="k", ls="--", lw=0.8)
        if row["crossed"]:
            top.plot(row["t_cross"], 1.0, "o", color="tab:red",
                     label=f"E = 2gr at t = {row['t_cross']:.4g} s, r = {row['r_cross']:.4g} m")
            top.legend(loc="lower right", fontsize=7)
        turns = top.twinx()
        turns.plot(run["t"], run["theta"] / (2 * np.pi), lw=0.6, color="0.5")
        turns.set_ylabel("θ / 2π (turns, grey)")
        top.set_xlabel("t (s)")
        top.set_ylabel("E / (2 g r) (blue; > 1: over the top)")
        top.set_title(f"{label}: pull {row['pull_speed']:g}, let {row['let_speed']:g} m/s, "
                      f"{row['impulse_duration']:g} s", fontsize=9)
        bottom.plot(run["x"], run["y"], lw=0.3, color="tab:blue")
        bottom.plot(0.0, 0.0, "k+", ms=10)
        bottom.set_aspect("equal", adjustable="datalim")
        bottom.set_xlabel("x (m)")
        bottom.set_ylabel("y (m)")
    return _finish(figure, "The heuristic (0.05, 0.95) with longer impulses or faster "
                           "speeds goes over the top", caption)
