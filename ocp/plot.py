"""The figure of one optimum, drawn from its solution table (``OCPResult.plot``).

It reads a DataFrame and a summary dict only, and never recomputes physics; the study's
other figures live in the application (``study.figures``).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import pandas as pd

__all__ = ["solution_figure", "swing_panel", "setup_text"]


def setup_text(summary: dict) -> str:
    c = summary["config"]
    p, lim = c["pendulum"], c["limits"]
    return (f"θ(0) = {p['theta']:g} rad, ω(0) = {p['omega']:g} rad/s, r(0) = {p['length']:g} m, "
            f"{-lim['pull_speed']:g} ≤ u ≤ {lim['let_speed']:g} m/s, "
            f"T = {c['horizon']['duration']:g} s, {summary['intervals']} intervals, "
            f"{summary['scheme']} degree {summary['degree']}")


def solution_figure(solution: pd.DataFrame, summary: dict,
                    dense: pd.DataFrame | None = None):
    """θ, r and u of one optimum.

    Parameters
    ----------
    solution : DataFrame
        Columns t, theta, omega, r, u of solution.csv (the nodes).
    summary : dict
        The result's summary (summary.json).
    dense : DataFrame, optional
        The same control re-simulated on an even grid (``OCPResult.sample``): θ and r are
        drawn from it, so that the swing is a curve and not a polyline through the nodes.
    """
    drawn = solution if dense is None else dense
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    axes[0].plot(drawn.t, drawn.theta, color="tab:blue", lw=0.9)
    axes[0].set_ylabel("θ (rad)")
    axes[1].plot(drawn.t, drawn.r, color="tab:green")
    axes[1].set_ylabel("r (m)")
    axes[2].step(drawn.t, drawn.u, where="post", color="tab:red", lw=0.9)
    axes[2].set_ylabel("u = r' (m/s)")
    axes[2].set_xlabel("t (s)")
    status = "verified" if summary["verified"] else "NOT verified"
    arcs = f", {len(summary['arcs'])} arcs" if summary.get("arcs") else ""
    fig.suptitle(f"Optimal forcing: E(T)/E(0) = {summary['resimulated_gain']:.4g} "
                 f"(re-simulated, {status}{arcs}); pull phase {summary['pull_phase']:.2f}, "
                 f"let phase {summary['let_phase']:.2f}; smallest cable tension "
                 f"{summary['min_tension']:.2g} m/s²", fontsize=10)
    axes[0].set_title(setup_text(summary), fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def swing_panel(ax, solution: pd.DataFrame) -> None:
    """θ(t) of one solution in ``ax`` (columns t, theta, u of solution.csv), the pull-in arcs
    (u < 0) shaded blue and the let-out arcs (u > 0) red."""
    t, u = solution.t.to_numpy(), solution.u.ffill().to_numpy()
    span = ax.get_xaxis_transform()  # x in data, y across the whole axes
    ax.fill_between(t, 0, 1, where=u < 0, step="post", transform=span, color="tab:blue",
                    alpha=0.15, lw=0, label="pull-in (u < 0)")
    ax.fill_between(t, 0, 1, where=u > 0, step="post", transform=span, color="tab:red",
                    alpha=0.15, lw=0, label="let-out (u > 0)")
    ax.plot(t, solution.theta, color="k", lw=0.8, label="θ")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("θ (rad)")
    ax.legend(fontsize=7, loc="upper left")
