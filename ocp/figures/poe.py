"""Figures of Poe's full-scale descent. They read the frames written by the ``poe`` command
and never compute physics; each returns a matplotlib Figure with the initial state written
on it. Saving is the command's job."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

__all__ = ["descent_figure", "periodic_figure"]

_COLOURS = {"uniform": "tab:green", "heuristic": "tab:blue", "optimal": "tab:red"}
_HOUR = 3600.0


def _finish(figure: Figure, title: str, caption: str) -> Figure:
    figure.suptitle(title)
    figure.text(0.01, 0.005, caption, fontsize=7, ha="left", va="bottom", color="0.3",
                wrap=True)
    figure.tight_layout(rect=(0, 0.04, 1, 1))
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
    """Amplitude (log scale), its relative difference to the slow flow, and the cable length
    against time in hours, per forcing: the direct simulation's turning points (solid), the
    slow-flow prediction (dashed), the r^(-3/4) law (dotted); over-the-top points marked
    with a cross."""
    figure, (top, middle, bottom) = plt.subplots(
        3, 1, figsize=(8.5, 9.0), sharex=True, gridspec_kw={"height_ratios": (2.2, 0.9, 1)})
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
        bottom.plot(run["t"] / _HOUR, run["r"], lw=1.0, color=colour, label=name)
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
    bottom.text(0.99, 0.04, "\n".join(_answer_line(n, a) for n, a in answers.items()),
                transform=bottom.transAxes, ha="right", va="bottom", fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    bottom.set_ylabel("cable length r (m)")
    bottom.set_xlabel("t (h)")
    bottom.legend(fontsize=8, loc="upper left")
    return _finish(figure, "Poe's scythe at full scale: amplitude and length over the descent",
                   caption)


def periodic_figure(table: pd.DataFrame, swing: pd.DataFrame, caption: str) -> Figure:
    """Left: per-swing exponent ``d ln(E/gr) / d ln r`` of the optimum and the heuristic
    against amplitude, one line per descent per swing (``table`` columns forcing,
    amplitude, descent, exponent). Right: one optimal swing and the heuristic's control
    (``swing`` columns t, theta, u_optimal, u_heuristic, dimensionless)."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(11.0, 4.6))
    for (name, descent), rows in table.groupby(["forcing", "descent"], sort=False):
        left.plot(rows["amplitude"], rows["exponent"], marker="o", ms=3, lw=0.8,
                  color=_COLOURS.get(name, "k"), alpha=0.4 + 0.6 * (descent == table[
                      "descent"].max()), label=f"{name}, δ = {descent:.2g}")
    left.set_xlabel("amplitude A (rad)")
    left.set_ylabel("d ln(E / g r) / d ln r  per swing")
    left.set_title("Per-swing gain exponent (uniform: -3/2 at small A)", fontsize=10)
    left.legend(fontsize=6, ncol=2)
    quarter = swing["t"].iloc[-1] / 4.0
    right.step(swing["t"] / quarter, swing["u_optimal"], where="post", color="tab:red",
               label="optimal u")
    right.step(swing["t"] / quarter, swing["u_heuristic"], where="post", color="tab:blue",
               lw=0.8, label="heuristic u (on the mesh)")
    right.set_xlabel("t / (T/4)   (0, 2, 4: extremes; 1, 3: bottoms)")
    right.set_ylabel("u (units of √(g r))")
    twin = right.twinx()
    twin.plot(swing["t"] / quarter, swing["theta"], color="0.6", lw=0.8)
    twin.set_ylabel("θ (rad)", color="0.5")
    right.legend(fontsize=8, loc="lower right")
    right.set_title("One optimal swing (bounds and budget of the heuristic)", fontsize=10)
    right.set_xticks(np.arange(5))
    return _finish(figure, "Periodic per-swing OCP (dimensionless: r = 1, g = 1)", caption)
