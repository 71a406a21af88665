"""Figures of Poe's full-scale descent. They read the frames written by the ``poe`` command
and never compute physics; each returns a matplotlib Figure with the initial state written
on it. Saving is the command's job."""

from __future__ import annotations

import math

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.figure import Figure

__all__ = ["descent_figure", "periodic_figure"]

_COLOURS = {"uniform": "tab:green", "heuristic": "tab:blue", "optimal": "tab:red"}
_HOUR = 3600.0


def _finish(figure: Figure, title: str, caption: str, bottom: float = 0.04) -> Figure:
    figure.suptitle(title)
    figure.text(0.01, 0.005, caption, fontsize=7, ha="left", va="bottom", color="0.3",
                wrap=True)
    figure.tight_layout(rect=(0, bottom, 1, 1))
    return figure


def _answer_line(name: str, answer: dict) -> str:
    if answer["over_the_top"]:
        line = (f"{name}: over the top at {answer['over_the_top_time_h']:.3g} h "
                f"(r = {answer['over_the_top_length_m']:.3g} m)")
    else:
        line = (f"{name}: {answer['amplitude_at_prisoner_rad']:.3g} rad at the prisoner "
                f"(slow flow {answer['slowflow_amplitude_at_prisoner_rad']:.3g})")
    critical = answer.get("slowflow_critical_release_angle_rad", math.nan)
    if math.isfinite(critical):
        line += f"; over the top first if θ(0) > {critical:.3g} rad"
    return line


def descent_figure(direct: pd.DataFrame, slowflow: pd.DataFrame, agreement: pd.DataFrame,
                   answers: dict, caption: str) -> Figure:
    """Per forcing against time in hours: the amplitude (log scale), its relative difference
    to the slow flow, and the horizontal reach of the swing (log scale). Direct simulation's
    turning points solid (``direct`` columns forcing, t, r, amplitude, reach), slow flow
    dashed, the r^(-3/4) law dotted; over-the-top points marked with a cross. The cable
    length is the same for every forcing (the same mean rate), so it is not drawn."""
    figure, (top, middle, bottom) = plt.subplots(
        3, 1, figsize=(8.5, 9.4), sharex=True, gridspec_kw={"height_ratios": (2.2, 0.9, 1.4)})
    for name, rows in agreement.groupby("forcing", sort=False):
        middle.plot(rows["t"] / _HOUR, 100 * rows["relative_difference"], lw=0.8,
                    color=_COLOURS.get(name, "k"), label=name)
    middle.axhline(0.0, color="0.6", lw=0.6)
    middle.set_ylabel("direct / slow flow - 1 (%)")
    middle.legend(fontsize=7, loc="upper left", ncol=3)
    for name, run in direct.groupby("forcing", sort=False):
        colour = _COLOURS.get(name, "k")
        top.plot(run["t"] / _HOUR, run["amplitude"], lw=1.2, color=colour,
                 label=f"{name} (direct)")
        bottom.plot(run["t"] / _HOUR, run["reach"], lw=1.0, color=colour, label=name)
        flow = slowflow[slowflow["forcing"] == name]
        top.plot(flow["t"] / _HOUR, flow["amplitude"], lw=1.0, ls="--", color="k", alpha=0.7)
        answer = answers.get(name, {})
        if answer.get("over_the_top"):
            top.plot(answer["over_the_top_time_h"], math.pi, marker="x", ms=10, color=colour)
    law = slowflow[slowflow["forcing"] == "power_law"]
    top.plot(law["t"] / _HOUR, law["amplitude"], lw=1.0, ls=":", color="0.4",
             label="θ(0) (r/r(0))^(-3/4)")
    top.plot([], [], ls="--", color="k", alpha=0.7, label="slow flow")
    top.set_yscale("log")
    top.set_ylabel("amplitude at turning points (rad)")
    top.legend(fontsize=8, loc="upper left")
    bottom.set_yscale("log")
    bottom.set_ylabel("reach r sin(min(A, π/2)) (m)")
    bottom.set_xlabel("t (h)")
    bottom.legend(fontsize=8, loc="upper left")
    figure.text(0.01, 0.05, "\n".join(_answer_line(n, a) for n, a in answers.items()),
                fontsize=8, ha="left", va="bottom")
    figure.suptitle("Poe's scythe at full scale: amplitude and reach over the descent")
    figure.text(0.01, 0.005, caption + "; A: amplitude; reach: how far the scythe sweeps to "
                "either side of the vertical", fontsize=7, ha="left", va="bottom",
                color="0.3", wrap=True)
    figure.tight_layout(rect=(0, 0.12, 1, 1))
    return figure


def _exponent_lines(axis, table: pd.DataFrame) -> None:
    """One line per (forcing, descent); one legend entry per forcing naming its δ range
    (the lines of one forcing nearly coincide: the exponent hardly depends on δ)."""
    largest = table["descent"].max()
    for (name, descent), rows in table.groupby(["forcing", "descent"], sort=False):
        axis.plot(rows["amplitude"], rows["exponent"], marker="o", ms=3, lw=0.8,
                  color=_COLOURS.get(name, "k"), alpha=0.4 + 0.6 * (descent == largest))
    for name, rows in table.groupby("forcing", sort=False):
        low, high, count = rows["descent"].min(), rows["descent"].max(), rows["descent"].nunique()
        axis.plot([], [], marker="o", ms=3, lw=0.8, color=_COLOURS.get(name, "k"),
                  label=f"{name}: {count} lines, δ = {low:.2g} to {high:.2g}")


def periodic_figure(table: pd.DataFrame, swing: pd.DataFrame, caption: str) -> Figure:
    """Left: per-swing exponent ``d ln(E/gr) / d ln r`` of the optimum and the heuristic
    against amplitude, one line per descent per swing (``table`` columns forcing,
    amplitude, descent, exponent). Right: one optimal swing and the heuristic's control
    (``swing`` columns t, theta, u_optimal, u_heuristic, dimensionless)."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.8))
    _exponent_lines(left, table)
    left.set_xlabel("amplitude A (rad)")
    left.set_ylabel("d ln(E / g r) / d ln r  per swing")
    left.set_title("Per-swing gain exponent (uniform lengthening, not drawn: -3/2 at small A)",
                   fontsize=9)
    left.legend(fontsize=7, title="darkest line: largest δ", title_fontsize=7)
    quarter = swing["t"].iloc[-1] / 4.0
    right.step(swing["t"] / quarter, swing["u_optimal"], where="post", color=_COLOURS[
        "optimal"], label="optimal u")
    right.step(swing["t"] / quarter, swing["u_heuristic"], where="post",
               color=_COLOURS["heuristic"], lw=0.8, label="heuristic u (on the mesh)")
    right.set_xlabel("t / (P/4)   (0, 2, 4: extremes; 1, 3: bottoms)")
    right.set_ylabel("u = r' (units of √(g r))")
    twin = right.twinx()
    twin.plot(swing["t"] / quarter, swing["theta"], color="0.6", lw=0.8)
    twin.set_ylabel("θ (rad), grey", color="0.5")
    right.plot([], [], color="0.6", lw=0.8, label="θ (right axis)")
    right.legend(fontsize=8, loc="lower right")
    right.set_title("One optimal swing (bounds and budget of the heuristic)", fontsize=10)
    right.set_xticks(np.arange(5))
    symbols = ("E: angular energy ½r²ω² + g r (1 - cos θ); A: amplitude; δ: net descent per "
               "swing in units of r; P: swing period; dimensionless units r = 1, g = 1")
    return _finish(figure, "Periodic per-swing OCP (dimensionless: r = 1, g = 1)",
                   f"{symbols}\n{caption}", bottom=0.08)
