"""Stability-chart figures (docs/MODEL.md §4), drawn from DataFrames only: no physics in here.

Inputs are the tables written by ``run_ocp.py mathieu``:

- chart: columns ``x, y, trace, stable`` on a full grid (``q, a`` or
  ``omega_ratio, epsilon``);
- boundaries: long format ``chart, source, tongue, side, q, a, omega_ratio, epsilon``;
- forcings: ``label, omega_ratio, epsilon`` (and ``omega_ratio_swing``, the position
  against the swing's own frequency, when known);
- the finite-amplitude chart ``amplitude, omega_ratio, epsilon, growth`` and its backbone
  table ``amplitude, swing_ratio, backbone, epsilon, left, right, measured``.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import ListedColormap, LogNorm
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

__all__ = ["mathieu_chart_figure", "hill_chart_figure", "hill_forcings_figure",
           "finite_amplitude_figure"]

_SHADE = ListedColormap(["#f4c7a1", "#ffffff"])  # 0: unstable, 1: stable
_TONGUE_COLOURS = plt.get_cmap("tab10")


def _shade(ax, chart: pd.DataFrame, x: str, y: str) -> None:
    grid = chart.pivot_table(index=y, columns=x, values="stable", aggfunc="first")
    ax.pcolormesh(grid.columns.to_numpy(), grid.index.to_numpy(), grid.to_numpy(float),
                  cmap=_SHADE, vmin=0, vmax=1, shading="nearest", rasterized=True)
    ax.set_xlim(grid.columns.min(), grid.columns.max())
    ax.set_ylim(grid.index.min(), grid.index.max())


def _shade_handles() -> list:
    return [Patch(facecolor=_SHADE(0), edgecolor="0.6", label="unstable, |tr M| > 2 (Floquet)"),
            Patch(facecolor=_SHADE(1), edgecolor="0.6", label="stable, |tr M| < 2 (Floquet)")]


def _curves(ax, rows: pd.DataFrame, x: str, y: str, order: str, style: dict,
            dash_b: bool = True) -> None:
    for (tongue, side), curve in rows.groupby(["tongue", "side"]):
        curve = curve.sort_values(order)
        colour = _TONGUE_COLOURS(int(tongue) % 10)
        extra = {"ls": "--"} if dash_b and side == "b" else {}
        ax.plot(curve[x], curve[y], color=colour, **{**style, **extra})


def _legend(ax, handles) -> None:
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
              frameon=False, borderaxespad=0.0)


def mathieu_chart_figure(chart: pd.DataFrame, boundaries: pd.DataFrame) -> plt.Figure:
    """Ince-Strutt chart over ``(q, a)``: Floquet shading, scipy's ``a_n, b_n`` over it.

    Parameters
    ----------
    chart : DataFrame
        Columns ``q, a, stable`` on a full grid.
    boundaries : DataFrame
        Rows with ``chart == "mathieu"``: ``source == "scipy"`` drawn as curves,
        ``source == "floquet"`` (this project's root finder) as dots.
    """
    fig, ax = plt.subplots(figsize=(10.0, 6.0))
    _shade(ax, chart, "q", "a")
    rows = boundaries[boundaries["chart"] == "mathieu"]
    _curves(ax, rows[rows["source"] == "scipy"], "q", "a", "q", {"lw": 1.4})
    dots = rows[rows["source"] == "floquet"]
    ax.plot(dots["q"], dots["a"], "k.", ms=3, label="Floquet root finder, tr M = ±2")
    for n in sorted(rows["tongue"].unique()):
        ax.plot([], [], color=_TONGUE_COLOURS(int(n) % 10), label=f"n = {n}")
    handles = _shade_handles() + [
        Line2D([], [], color="0.2", ls="-", label="a_n(q), scipy.special.mathieu_a"),
        Line2D([], [], color="0.2", ls="--", label="b_n(q), scipy.special.mathieu_b"),
    ] + ax.get_legend_handles_labels()[0]
    _legend(ax, handles)
    ax.set_xlabel("q (dimensionless modulation parameter)")
    ax.set_ylabel("a (dimensionless stiffness parameter)")
    ax.set_title("Mathieu equation y'' + (a - 2q cos 2τ) y = 0: Ince–Strutt chart")
    fig.tight_layout()
    return fig


def _hill_panel(ax, chart: pd.DataFrame, boundaries: pd.DataFrame) -> list:
    """Shading and boundaries of one pendulum-chart panel; returns the legend handles."""
    _shade(ax, chart, "omega_ratio", "epsilon")
    hill = boundaries[boundaries["chart"] == "hill"]
    _curves(ax, hill[hill["source"] == "floquet"], "omega_ratio", "epsilon", "epsilon",
            {"lw": 1.8}, dash_b=False)
    first = hill[hill["source"] == "first_order"]
    for branch in (first[first["q"] < 0], first[first["q"] > 0]):
        _curves(ax, branch, "omega_ratio", "epsilon", "q",
                {"lw": 1.2, "alpha": 0.9, "ls": ":"}, dash_b=False)
    ax.set_xlabel("Ω/ω0 (dimensionless modulation frequency)")
    ax.set_ylabel("ε (dimensionless relative modulation depth)")
    tongues = [Line2D([], [], color=_TONGUE_COLOURS(int(n) % 10), lw=3,
                      label=f"tongue n = {n} (tip Ω/ω0 = 2/{n})")
               for n in sorted(hill["tongue"].unique())]
    return _shade_handles() + [
        Line2D([], [], color="0.2", lw=1.8, label="exact Hill boundary (Floquet, tr M = ±2)"),
        Line2D([], [], color="0.2", lw=1.2, ls=":",
               label="first-order Mathieu boundary\n(scipy a_n, b_n through a = 4ω0²/Ω²,\n"
               " q = -2ε(Ω² - ω0²)/Ω²)"),
    ] + tongues


def _physical_axis(ax, omega0: float | None) -> None:
    if omega0 is not None:
        top = ax.secondary_xaxis("top", functions=(lambda v: v * omega0, lambda v: v / omega0))
        top.set_xlabel(f"Ω, rad/s (ω0 = {omega0:.4g} rad/s)")
        ax.spines["top"].set_visible(False)  # the secondary axis draws its own spine


SWING_COLOUR = "0.25"
"""Arrows and hollow markers of the placement at the swing's own frequency: a dark grey,
apart from every tongue colour (tab10)."""

STABLE_NOTE = ("Shading: the small-angle (linear) chart. \"Stable\" there means that a small "
               "swing stays bounded under r = L(1 + ε cos Ωt); it says nothing of a large, "
               "nonlinear swing, whose\nfrequency ω(A) is lower (hollow markers), nor of a "
               "forcing that is not one sinusoid: an optimum can gain energy many times over "
               "while its marker lies in a \"stable\" region.")


def _markers(ax, forcings: pd.DataFrame) -> None:
    """One marker shape per forcing (named in the legend, not on the axes, where markers
    of nearby forcings would overlap their labels): filled at Ω/ω0, hollow at Ω/ω(A)."""
    markers = "o^sDvP*Xh<>"
    swing = forcings["omega_ratio_swing"] if "omega_ratio_swing" in forcings else None
    for i, row in enumerate(forcings.itertuples(index=False)):
        marker = markers[i % len(markers)]
        ax.plot(row.omega_ratio, row.epsilon, marker, ms=9, mfc="k", mec="w", zorder=5,
                label=str(row.label))
        if swing is not None and np.isfinite(swing.iloc[i]):
            ax.annotate("", xy=(swing.iloc[i], row.epsilon), xytext=(row.omega_ratio, row.epsilon),
                        zorder=5, arrowprops={"arrowstyle": "->", "color": SWING_COLOUR,
                                              "lw": 1.2, "ls": "--", "shrinkA": 5,
                                              "shrinkB": 5})
            ax.plot(swing.iloc[i], row.epsilon, marker, ms=9, mfc="none", mec=SWING_COLOUR,
                    mew=1.6, zorder=5)


def _mark_zoom(ax, zoom: pd.DataFrame) -> None:
    """The zoom panel's region on the full chart, where the forcings are too small to see."""
    x0, x1 = zoom["omega_ratio"].min(), zoom["omega_ratio"].max()
    y0, y1 = zoom["epsilon"].min(), zoom["epsilon"].max()
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="k", lw=1.2,
                               zorder=6))
    ax.annotate("forcings: see the zoom", ((x0 + x1) / 2, y1), xytext=(0, 24),
                textcoords="offset points", ha="center", fontsize=8,
                arrowprops={"arrowstyle": "->", "color": "k", "lw": 0.8},
                bbox={"boxstyle": "round,pad=0.2", "fc": "w", "alpha": 0.9})


def hill_chart_figure(chart: pd.DataFrame, boundaries: pd.DataFrame,
                      omega0: float | None = None) -> plt.Figure:
    """Pendulum chart over ``(Omega/omega0, epsilon)``: exact Hill tongues and first order.

    Parameters
    ----------
    chart : DataFrame
        Columns ``omega_ratio, epsilon, stable`` on a full grid.
    boundaries : DataFrame
        Rows with ``chart == "hill"``: ``source == "floquet"`` (exact, solid) and
        ``source == "first_order"`` (scipy's curves through the first-order map, dotted).
    omega0 : float, optional
        Reference frequency, rad/s, for a secondary axis in physical units.
    """
    fig, ax = plt.subplots(figsize=(11.0, 6.0))
    _legend(ax, _hill_panel(ax, chart, boundaries))
    _physical_axis(ax, omega0)
    ax.set_title("Pendulum r = L(1 + ε cos Ωt), small angles: x'' + ((g - r'')/r) x = 0",
                 fontsize=10)
    fig.tight_layout()
    return fig


def hill_forcings_figure(chart: pd.DataFrame, boundaries: pd.DataFrame,
                         forcings: pd.DataFrame, omega0: float | None = None,
                         zoom: pd.DataFrame | None = None) -> plt.Figure:
    """The pendulum chart with each studied forcing as a labelled marker.

    Parameters
    ----------
    chart, boundaries, omega0
        As for :func:`hill_chart_figure`.
    forcings : DataFrame
        Columns ``label, omega_ratio, epsilon`` (dominant modulation of each r(t)); with
        ``omega_ratio_swing`` an arrow leads from each filled marker (Omega/omega0) to a
        hollow one at Omega/omega(A), the forcing against its swing's own frequency.
    zoom : DataFrame, optional
        A finer chart (same columns as ``chart``) around the forcings, drawn as a second
        panel (forcings usually have a small depth).
    """
    panels = 1 if zoom is None else 2
    fig, axes = plt.subplots(1, panels, figsize=(8.0 + 5.5 * (panels - 1), 6.6),
                             squeeze=False, layout="constrained")
    handles = _hill_panel(axes[0, 0], chart, boundaries)
    _physical_axis(axes[0, 0], omega0)
    axes[0, 0].set_title("Forcings at their dominant modulation (Ω/ω0, ε)", fontsize=10)
    if zoom is not None:
        _hill_panel(axes[0, 1], zoom, boundaries)
        axes[0, 1].set_title("zoom around the forcings (finer grid)", fontsize=10)
        _mark_zoom(axes[0, 0], zoom)
    _markers(axes[0, -1], forcings)
    if "omega_ratio_swing" in forcings and forcings["omega_ratio_swing"].notna().any():
        handles = handles + [Line2D([], [], color=SWING_COLOUR, marker="o", mfc="none",
                                    ls="--", label="→ at Ω/ω(A): against the swing's own\n"
                                    "frequency ω(A) = ω0 π / (2K(sin(A/2)))")]
    _legend(axes[0, -1], handles + axes[0, -1].get_legend_handles_labels()[0])
    fig.get_layout_engine().set(h_pad=0.1)
    fig.supxlabel(STABLE_NOTE, fontsize=8, ha="left", x=0.01)
    return fig


def _growth_norm(chart: pd.DataFrame) -> LogNorm:
    top = float(np.nanmax(chart["growth"].to_numpy(float), initial=1.0))
    return LogNorm(vmin=1.0, vmax=max(top, 1.0 + 1e-6))


def _amplitude_panel(ax, rows: pd.DataFrame, boundaries: pd.DataFrame, line: pd.Series,
                     norm: LogNorm):
    grid = rows.pivot_table(index="epsilon", columns="omega_ratio", values="growth",
                            aggfunc="first", dropna=False)
    values = np.ma.masked_where(~(grid.to_numpy(float) > 1.0), grid.to_numpy(float))
    mesh = ax.pcolormesh(grid.columns, grid.index, values, cmap="magma_r", norm=norm,
                         shading="nearest", rasterized=True)
    first = boundaries[(boundaries["chart"] == "hill") & (boundaries["source"] == "floquet")
                       & (boundaries["tongue"] == 1)]
    for _, curve in first.groupby("side"):
        curve = curve.sort_values("epsilon")
        ax.plot(curve["omega_ratio"], curve["epsilon"], color="tab:blue", lw=1.4)
    for edge in _tongue_edges(grid):
        ax.plot(*edge, color="k", lw=0.8)
    ax.axvline(line["backbone"], color="k", ls="--", lw=1.0)
    ax.plot(line["measured"], line["epsilon"], "k|", ms=12, mew=2)
    ax.set_xlim(grid.columns.min(), grid.columns.max())
    ax.set_ylim(grid.index.min(), grid.index.max())
    ax.set_title(f"A = {line['amplitude']:g} rad: ω(A)/ω0 = {line['swing_ratio']:.4f}",
                 fontsize=10)
    ax.set_xlabel("Ω/ω0")
    ax.set_ylabel("ε")
    return mesh


def _tongue_edges(grid: pd.DataFrame) -> list[tuple[np.ndarray, np.ndarray]]:
    """The left and right edge of the gaining region (growth > 1), one point per row of ε:
    halfway between the outermost gaining cell and its neighbour outside. The gain does not
    fall continuously to 1 at the edge (beyond it no phase locks), so a contour of the
    field would trace the cells as a staircase; a line through the row edges does not."""
    omega = grid.columns.to_numpy(float)
    half = 0.5 * (omega[1] - omega[0]) if omega.size > 1 else 0.0
    gaining = np.nan_to_num(grid.to_numpy(float), nan=0.0) > 1.0
    rows = np.flatnonzero(gaining.any(axis=1))
    if rows.size == 0:
        return []
    eps = grid.index.to_numpy(float)[rows]
    left = np.array([omega[np.argmax(gaining[i])] for i in rows]) - half
    right = np.array([omega[omega.size - 1 - np.argmax(gaining[i][::-1])] for i in rows]) + half
    return [(left, eps), (right, eps)]


def _key_panel(ax, mesh, epsilon: float) -> None:
    """The grid's spare cell: the colour bar and what the marks on the panels mean."""
    ax.set_axis_off()
    if mesh is not None:
        cax = ax.inset_axes([0.0, 0.05, 0.07, 0.9])
        ax.figure.colorbar(mesh, cax=cax,
                           label="E(T)/E(0) per modulation period,\nbest locked phase "
                           "(capped at 2/(1 - cos A):\na turning point lies below the top)")
    handles = [Line2D([], [], color="tab:blue", lw=1.4, label="small-angle tongue (Floquet)"),
               Line2D([], [], color="k", lw=0.8, label="edge of the gain (E(T)/E(0) = 1)"),
               Line2D([], [], color="k", ls="--", lw=1.0, label="backbone 2ω(A)/ω0"),
               Line2D([], [], color="k", marker="|", ms=12, mew=2, ls="none",
                      label=f"tongue centre measured at ε = {epsilon:g}")]
    ax.legend(handles=handles, loc="center left", bbox_to_anchor=(0.42, 0.5), fontsize=8,
              frameon=False)


def _overlay_panel(ax, chart: pd.DataFrame, boundaries: pd.DataFrame) -> None:
    colours = plt.get_cmap("viridis")
    amplitudes = sorted(chart["amplitude"].unique())
    for i, amplitude in enumerate(amplitudes):
        grid = chart[chart["amplitude"] == amplitude].pivot_table(
            index="epsilon", columns="omega_ratio", values="growth", aggfunc="first",
            dropna=False)
        colour = colours(i / max(len(amplitudes) - 1, 1))
        for edge in _tongue_edges(grid):
            ax.plot(*edge, color=colour, lw=1.5)
        ax.plot([], [], color=colour, label=f"A = {amplitude:g} rad")
    first = boundaries[(boundaries["chart"] == "hill") & (boundaries["source"] == "floquet")
                       & (boundaries["tongue"] == 1)]
    for side, curve in first.groupby("side"):
        curve = curve.sort_values("epsilon")
        ax.plot(curve["omega_ratio"], curve["epsilon"], color="tab:blue", lw=1.4, ls=":",
                label="small angle (Floquet)" if side == "a" else None)
    ax.set_xlim(chart["omega_ratio"].min(), chart["omega_ratio"].max())
    ax.set_ylim(chart["epsilon"].min(), chart["epsilon"].max())
    ax.set_title("tongue edges (gain > 1) for every A", fontsize=10)
    ax.set_xlabel("Ω/ω0")
    ax.set_ylabel("ε")
    ax.legend(fontsize=7, loc="upper left")


def finite_amplitude_figure(chart: pd.DataFrame, boundaries: pd.DataFrame,
                            backbone: pd.DataFrame) -> plt.Figure:
    """The principal tongue of the exact pendulum at each swing amplitude.

    One panel per amplitude: the energy gain per modulation period at the best locked
    phase, shaded where it exceeds 1, with the small-angle (Floquet) boundary of the first
    tongue (blue), the backbone 2 omega(A)/omega0 (dashed) and the measured tongue centre
    at the backbone table's epsilon (bar); a last panel overlays every amplitude's edges.

    Parameters
    ----------
    chart : DataFrame
        ``amplitude, omega_ratio, epsilon, growth`` on a full grid per amplitude.
    boundaries : DataFrame
        As for :func:`hill_chart_figure` (the Hill Floquet rows of tongue 1 are drawn).
    backbone : DataFrame
        One row per amplitude: ``amplitude, swing_ratio, backbone, epsilon, measured``.
    """
    amplitudes = sorted(chart["amplitude"].unique())
    cols = 3 if len(amplitudes) > 2 else len(amplitudes) + 1
    rows = int(np.ceil((len(amplitudes) + 1) / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.4 * cols + 1.0, 3.6 * rows),
                             squeeze=False, layout="constrained")
    norm = _growth_norm(chart)
    lines = backbone.set_index("amplitude")
    mesh = None
    for ax, amplitude in zip(axes.ravel(), amplitudes, strict=False):
        line = lines.loc[amplitude].copy()
        line["amplitude"] = amplitude
        mesh = _amplitude_panel(ax, chart[chart["amplitude"] == amplitude], boundaries, line,
                                norm)
    _overlay_panel(axes.ravel()[len(amplitudes)], chart, boundaries)
    spare = axes.ravel()[len(amplitudes) + 1:]
    for ax in spare[1:]:
        ax.set_visible(False)
    epsilon = float(backbone["epsilon"].iloc[0]) if len(backbone) else float("nan")
    if len(spare):
        _key_panel(spare[0], mesh, epsilon)
    elif mesh is not None:
        fig.colorbar(mesh, ax=axes.ravel().tolist(), shrink=0.8,
                     label="E(T)/E(0) per modulation period, best locked phase")
    fig.suptitle("Exact pendulum, r = L(1 + ε cos Ωt), swing of amplitude A: where it gains "
                 "energy (blue: small-angle tongue; dashed: backbone 2ω(A)/ω0)", fontsize=10)
    return fig
