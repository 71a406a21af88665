"""Trade-off figures of a sweep, drawn from sweep.csv only (no physics in here).

One figure per varied key: the re-simulated gain E(T)/E(0) against that key, one line
per combination of the other varied keys. Cases that failed are not joined into the
lines; they are marked by a red x on the axis at their value and counted in the title.
An infinite value (``limits.stroke = inf``: no budget) has no place on the axis: its gain
is drawn as a dashed horizontal line across the figure, in its line's colour, and named in
the legend. An axis whose positive values span more than a decade is logarithmic.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.ticker import FuncFormatter

__all__ = ["tradeoff_figures", "tradeoff_figure", "axis_label", "UNITS", "NAMES"]

UNITS = MappingProxyType({
    "pendulum.g": "m/s²", "pendulum.length": "m", "pendulum.theta": "rad",
    "pendulum.omega": "rad/s", "limits.pull_speed": "m/s", "limits.let_speed": "m/s",
    "limits.min_descent_rate": "m/s", "limits.max_descent_rate": "m/s",
    "limits.min_length": "m", "limits.max_length": "m", "limits.stroke": "m",
    "limits.min_tension": "m/s²", "limits.max_angle": "rad",
    "horizon.duration": "s", "method.scheme": "", "method.degree": "",
    "method.intervals": "",
})
"""Unit of each configuration key ("" for the method's dimensionless settings)."""

NAMES = MappingProxyType({
    "pendulum.g": "gravity g", "pendulum.length": "initial cable length r(0)",
    "pendulum.theta": "initial angle θ(0)", "pendulum.omega": "initial angular velocity ω(0)",
    "limits.pull_speed": "largest pull-in speed", "limits.let_speed": "largest let-out speed",
    "limits.min_descent_rate": "least mean descent rate (r(T) − r(0))/T",
    "limits.max_descent_rate": "largest mean descent rate (r(T) − r(0))/T",
    "limits.min_length": "shortest cable", "limits.max_length": "longest cable",
    "limits.stroke": "stroke budget ∫|u| dt", "limits.min_tension": "least cable tension",
    "limits.max_angle": "largest |θ|", "horizon.duration": "horizon T",
    "method.scheme": "collocation scheme", "method.degree": "collocation degree",
    "method.intervals": "mesh intervals",
})
"""What each configuration key is, in words, for axis labels and legends."""

FAILED_MARK_Y = 0.02
"""Height of the failed-case marks, as a fraction of the axes."""

DECADE = 10.0
"""An axis whose positive values span more than this ratio is drawn logarithmic."""


def axis_label(key: str) -> str:
    """``name (unit)`` with the configuration key after it, e.g. ``stroke budget ∫|u| dt
    (m) [limits.stroke]``."""
    unit = UNITS.get(key, "")
    name = NAMES.get(key, key)
    return f"{name} ({unit}) [{key}]" if unit else f"{name} [{key}]"


def _value_text(value) -> str:
    """A swept value as a tick label: ``%g``, ∞ for an infinite one."""
    if isinstance(value, float):
        return "∞" if math.isinf(value) else f"{value:g}"
    return str(value)


def _short_name(key: str) -> str:
    """The name without its formula: ``stroke budget``, ``least mean descent rate``."""
    return NAMES.get(key, key).split(" (")[0].split(" ∫")[0]


def _legend_text(keys: list[str], values: tuple) -> str:
    return ", ".join(f"{_short_name(k)} {_value_text(v)} {UNITS.get(k, '')}".strip()
                     for k, v in zip(keys, values, strict=True))


def _spans_decades(values) -> bool:
    positive = np.asarray([v for v in values if v > 0 and math.isfinite(v)], float)
    return (positive.size == len(values) and positive.size > 1
            and positive.max() / positive.min() > DECADE)


def _minor_label(value: float, _position=None) -> str:
    """Plain numbers at 2 and 5 of each decade of a log axis, none at the others."""
    mantissa = value / 10.0 ** math.floor(math.log10(value) + 1e-9)
    return f"{value:g}" if round(mantissa) in (2, 5) else ""


def _positions(values: pd.Series) -> dict:
    """x position of each distinct finite value: itself if numeric, 0, 1, 2, ... in order of
    appearance for text values (infinite values get none: they are drawn as lines)."""
    distinct = list(dict.fromkeys(values))
    if not pd.api.types.is_numeric_dtype(values):
        return {value: float(i) for i, value in enumerate(distinct)}
    return {v: float(v) for v in distinct if math.isfinite(v)}


def tradeoff_figure(results: pd.DataFrame, key: str, others: list[str]):
    """Gain against ``key``, one line per combination of ``others`` (sweep.csv columns).

    Parameters
    ----------
    results : DataFrame
        sweep.csv: the varied keys, ``success`` and ``resimulated_gain`` at least.
    key : str
        The varied key on the x axis.
    others : list of str
        The other varied keys.
    """
    fig, ax = plt.subplots(figsize=(8, 5.4), layout="constrained")
    where = _positions(results[key])
    groups = results.groupby(others, sort=False) if others else [((), results)]
    for values, group in groups:
        values = values if isinstance(values, tuple) else (values,)
        good = group[group.success.astype(bool)]
        at = good[key].map(where)
        finite = good.assign(x=at)[at.notna()].sort_values("x")
        line, = ax.plot(finite.x, finite.resimulated_gain, marker="o", lw=1.2,
                        label=_legend_text(others, values) or "gain")
        for gain in good[at.isna()].resimulated_gain:  # key = inf: no place on the axis
            ax.axhline(gain, color=line.get_color(), ls="--", lw=1.0,
                       label=f"{_short_name(key)} ∞{', ' if others else ''}"
                             f"{_legend_text(others, values)}: E(T)/E(0) = {gain:.4g}")
    failed = results[~results.success.astype(bool)]
    failed_x = failed[key].map(where).dropna()
    ax.plot(failed_x, [FAILED_MARK_Y] * len(failed_x), "x", color="tab:red", ms=8,
            transform=ax.get_xaxis_transform(), label="failed case" if len(failed) else None)
    if pd.api.types.is_numeric_dtype(results[key]) and _spans_decades(list(where)):
        ax.set_xscale("log")
    ticks = sorted(where.items(), key=lambda item: item[1])
    ax.set_xticks([x for _, x in ticks], [_value_text(v) for v, _ in ticks])
    ax.minorticks_off()
    if _spans_decades(results.resimulated_gain[results.success.astype(bool)].tolist()):
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(_minor_label))
    ax.set_xlabel(axis_label(key))
    ax.set_ylabel("E(T)/E(0), re-simulated")
    note = f"; {len(failed)} of {len(results)} cases failed" if len(failed) else ""
    ax.set_title(f"Gain against the {NAMES.get(key, key)}{note}", fontsize=11)
    fig.legend(loc="outside lower center", fontsize=8, frameon=False)
    ax.grid(alpha=0.3, which="both")
    return fig


def tradeoff_figures(results: pd.DataFrame, keys: list[str]) -> dict:
    """One :func:`tradeoff_figure` per varied key (key -> Figure)."""
    return {key: tradeoff_figure(results, key, [k for k in keys if k != key]) for key in keys}
