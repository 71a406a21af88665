"""``run_ocp.py mathieu``: the small-angle Mathieu and Hill stability charts.

Writes into ``--out``:

- ``mathieu_chart.csv``: ``q, a, trace, stable`` (canonical Mathieu, full grid);
- ``hill_chart.csv``: ``omega_ratio, epsilon, trace, stable`` (exact Hill, full grid);
- ``tongue_boundaries.csv``: long format ``chart, source, tongue, side, q, a,
  omega_ratio, epsilon`` (NaN where a coordinate does not apply);
- ``forcings_placed.csv`` (with ``--forcings``): the forcings with their first-order
  ``a, q`` and the exact Hill ``trace, stable, growth_per_period`` at their point;
- ``hill_zoom_chart.csv`` (with ``--forcings``): the Hill chart on a finer grid around
  the forcings (same columns as ``hill_chart.csv``);
- ``forcings.csv`` (with ``--forcings``): the forcings as read, so that the folder holds
  its own input;
- ``mathieu_chart.png``, ``hill_chart.png``, ``hill_chart_forcings.png`` (with
  ``--forcings``), ``mathieu_config.json`` (ranges, resolution, g, L, omega0, checks) and
  ``mathieu_timing.json`` (the chart's wall time).

Every option is checked, and the forcings read, before any work (:func:`check`); the folder
is written whole and swapped in (:mod:`ocp.folders`).
"""

from __future__ import annotations

import argparse
import logging
import time

import numpy as np
import pandas as pd
from scipy.special import mathieu_a, mathieu_b

from models.checks import (
    InputError,
    check_finite,
    check_int_range,
    check_memory,
    check_nonnegative,
    check_positive,
)
from models.dynamics import G
from models.hill import (
    first_order_boundary,
    hill_boundary,
    hill_multipliers,
    hill_to_mathieu,
    hill_trace,
)
from models.linear import constant_length_model, natural_frequency
from models.mathieu import characteristic_value, monodromy_trace
from ocp.commands import HELP
from ocp.folders import ResultFolder, check_out_dir
from ocp.io import save_figure, split_timings, write_csv, write_json

__all__ = ["add_parser", "check", "run", "read_forcings", "chart_frames", "zoom_frame",
           "boundary_frame"]

SIGNATURE = ("mathieu_config.json",)
BYTES_PER_POINT = 400
"""Memory per point of a resolution^2 chart, bytes: 121 measured (tracemalloc, peak of
chart_frames at resolution 200, both charts), with room for the zoom and the tables."""

_LOG = logging.getLogger(__name__)
BOUNDARY_COLUMNS = ("chart", "source", "tongue", "side", "q", "a", "omega_ratio", "epsilon")
MAX_BOUNDARY_ERROR = 1e-5  # verification threshold vs scipy, in a


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``mathieu`` and its options."""
    p = subparsers.add_parser(
        "mathieu", help=HELP["mathieu"],
        description="Floquet stability charts of the canonical Mathieu equation and of the "
        "pendulum with r = L(1 + eps cos Omega t), tongue boundaries, studied forcings.")
    p.add_argument("--out", default="results/mathieu", help="output folder")
    p.add_argument("--resolution", type=int, default=200,
                   help="grid points per axis (2 to 4000)")
    p.add_argument("--forcings", default=None, help="CSV with label, omega_ratio, epsilon")
    p.add_argument("--q-max", type=float, default=10.0, help="Mathieu chart: q in [0, q_max]")
    p.add_argument("--a-range", type=float, nargs=2, default=(-15.0, 30.0),
                   metavar=("A_MIN", "A_MAX"), help="Mathieu chart: range of a")
    p.add_argument("--omega-range", type=float, nargs=2, default=(0.35, 4.5),
                   metavar=("MIN", "MAX"), help="Hill chart: range of Omega/omega0 (> 0)")
    p.add_argument("--epsilon-max", type=float, default=0.6,
                   help="Hill chart: epsilon in [0, eps_max], eps_max < 1")
    p.add_argument("--tongues", type=int, default=5, help="tongues traced (n = 1..N)")
    p.add_argument("--length", type=float, default=10.0, help="L, m (sets omega0 = sqrt(g/L))")
    p.add_argument("--g", type=float, default=G, help="gravity, m/s^2")
    return p


def _settings(args) -> dict:
    res = check_int_range("--resolution", args.resolution, 2, 4000)
    q_max = check_positive("--q-max", args.q_max)
    a_min, a_max = (check_finite("--a-range", v) for v in args.a_range)
    w_min, w_max = (check_positive("--omega-range", v) for v in args.omega_range)
    eps_max = check_positive("--epsilon-max", args.epsilon_max)
    if not a_min < a_max or not w_min < w_max:
        raise InputError(f"ranges must be increasing, got a {args.a_range}, "
                         f"omega {args.omega_range}")
    if eps_max >= 1:
        raise InputError(f"--epsilon-max must be < 1 (r > 0), got {args.epsilon_max!r}")
    return {"resolution": res, "q_range": [0.0, q_max], "a_range": [a_min, a_max],
            "omega_ratio_range": [w_min, w_max], "epsilon_range": [0.0, eps_max],
            "tongues": check_int_range("--tongues", args.tongues, 1, 8),
            "length_m": check_positive("--length", args.length),
            "g_m_s2": check_positive("--g", args.g)}


def read_forcings(path: str) -> pd.DataFrame:
    """Read and check a forcings CSV (``label, omega_ratio, epsilon``)."""
    try:
        table = pd.read_csv(path, encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"--forcings {path!r}: not UTF-8 text (byte 0x{exc.object[exc.start]:02x}"
                         f" at offset {exc.start})") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise InputError(f"--forcings: cannot read {path!r}: {exc}") from None
    missing = {"label", "omega_ratio", "epsilon"} - set(table.columns)
    if missing:
        raise InputError(f"--forcings {path!r} lacks column(s) {', '.join(sorted(missing))}")
    for row in table.itertuples(index=False):
        check_positive(f"omega_ratio of forcing {row.label!r}", row.omega_ratio)
        eps = check_nonnegative(f"epsilon of forcing {row.label!r}", row.epsilon)
        if eps >= 1:
            raise InputError(f"epsilon of forcing {row.label!r} must be < 1, got {eps!r}")
    return table[["label", "omega_ratio", "epsilon"]].astype(
        {"omega_ratio": float, "epsilon": float})


def _include_forcings(settings: dict, forcings: pd.DataFrame) -> None:
    lo, hi = settings["omega_ratio_range"]
    settings["omega_ratio_range"] = [min(lo, 0.9 * forcings["omega_ratio"].min()),
                                     max(hi, 1.1 * forcings["omega_ratio"].max())]
    eps = settings["epsilon_range"][1]
    settings["epsilon_range"][1] = min(max(eps, 1.1 * forcings["epsilon"].max()), 0.95)


def chart_frames(settings: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The Mathieu and Hill charts on ``resolution x resolution`` grids."""
    n = settings["resolution"]
    q, a = np.meshgrid(np.linspace(*settings["q_range"], n), np.linspace(*settings["a_range"], n))
    trace = monodromy_trace(a, q)
    mathieu = pd.DataFrame({"q": q.ravel(), "a": a.ravel(), "trace": trace.ravel(),
                            "stable": np.abs(trace.ravel()) < 2.0})
    rho, eps = np.meshgrid(np.linspace(*settings["omega_ratio_range"], n),
                           np.linspace(*settings["epsilon_range"], n))
    trace = hill_trace(rho, eps)
    hill = pd.DataFrame({"omega_ratio": rho.ravel(), "epsilon": eps.ravel(),
                         "trace": trace.ravel(), "stable": np.abs(trace.ravel()) < 2.0})
    return mathieu, hill


def zoom_frame(settings: dict, forcings: pd.DataFrame) -> pd.DataFrame:
    """The Hill chart on a finer grid around the forcings (same columns as hill_chart)."""
    top = max(2.0 * forcings["epsilon"].max(), 0.01)
    top = min(top, settings["epsilon_range"][1])
    half = max(0.05, 3.0 * top)  # the first tongue's half-width in rho is ~1.5 eps
    lo = max(forcings["omega_ratio"].min() - half, 0.5 * forcings["omega_ratio"].min())
    n = settings["resolution"]
    rho, eps = np.meshgrid(np.linspace(lo, forcings["omega_ratio"].max() + half, n),
                           np.linspace(0.0, top, n))
    trace = hill_trace(rho, eps)
    return pd.DataFrame({"omega_ratio": rho.ravel(), "epsilon": eps.ravel(),
                         "trace": trace.ravel(), "stable": np.abs(trace.ravel()) < 2.0})


def _rows(chart, source, n, side, **columns) -> pd.DataFrame:
    frame = pd.DataFrame(columns)
    frame.insert(0, "side", side)
    frame.insert(0, "tongue", n)
    frame.insert(0, "source", source)
    frame.insert(0, "chart", chart)
    return frame.reindex(columns=list(BOUNDARY_COLUMNS))


def _curves(tongues: int) -> list[tuple[int, str]]:
    return [(n, s) for n in range(tongues + 1) for s in "ab" if not (s == "b" and n == 0)]


def _mathieu_boundaries(settings: dict) -> list[pd.DataFrame]:
    q_dense = np.linspace(*settings["q_range"], 201)
    q_roots = np.linspace(*settings["q_range"], 41)
    frames = []
    for n, side in _curves(settings["tongues"]):
        ref = mathieu_a if side == "a" else mathieu_b
        frames.append(_rows("mathieu", "scipy", n, side, q=q_dense, a=ref(n, q_dense) + 0.0))
        frames.append(_rows("mathieu", "floquet", n, side, q=q_roots,
                            a=characteristic_value(n, side, q_roots)))
    return frames


def _hill_boundaries(settings: dict) -> list[pd.DataFrame]:
    w_lo, w_hi = settings["omega_ratio_range"]
    eps_max = settings["epsilon_range"][1]
    eps = np.unique(np.concatenate([np.linspace(0.0, 0.05 * eps_max, 11),
                                    np.linspace(0.0, eps_max, 41)]))  # dense near the tips
    q = np.linspace(-8.0, 8.0, 1601)
    frames = []
    for n, side in _curves(settings["tongues"])[1:]:
        rho = hill_boundary(n, side, eps)
        frames.append(_rows("hill", "floquet", n, side, a=4.0 / rho**2, omega_ratio=rho,
                            epsilon=eps))
        rho1, eps1 = first_order_boundary(n, side, q)
        a1 = mathieu_a(n, q) if side == "a" else mathieu_b(n, q)
        keep = (eps1 >= 0) & (eps1 <= eps_max) & (rho1 >= w_lo) & (rho1 <= w_hi)
        frames.append(_rows("hill", "first_order", n, side, q=q[keep], a=a1[keep],
                            omega_ratio=rho1[keep], epsilon=eps1[keep]))
    return frames


def boundary_frame(settings: dict) -> pd.DataFrame:
    """All tongue boundaries, long format (see the module docstring)."""
    frames = _mathieu_boundaries(settings) + _hill_boundaries(settings)
    table = pd.concat(frames, ignore_index=True)
    return table[~(table["chart"].eq("hill") & table["omega_ratio"].isna())]


def _boundary_error(boundaries: pd.DataFrame) -> float:
    rows = boundaries[(boundaries["chart"] == "mathieu") & (boundaries["source"] == "floquet")]
    errors = [np.max(np.abs(g["a"].to_numpy() - (mathieu_a if s == "a" else mathieu_b)(
        n, g["q"].to_numpy()))) for (n, s), g in rows.groupby(["tongue", "side"])]
    return float(max(errors))


def _place(forcings: pd.DataFrame) -> pd.DataFrame:
    rho, eps = forcings["omega_ratio"].to_numpy(), forcings["epsilon"].to_numpy()
    a, q = hill_to_mathieu(rho, eps)
    trace = hill_trace(rho, eps)
    growth = np.abs(hill_multipliers(rho, eps)[..., 0])
    return forcings.assign(a=a, q=q, trace=trace, stable=np.abs(trace) < 2.0,
                           growth_per_period=growth)


def check(args) -> tuple[dict, pd.DataFrame | None]:
    """Every check before any work: the options, the forcings, memory, the output folder.

    Returns the chart settings (widened to hold the forcings) and the forcings (or None)."""
    settings = _settings(args)
    forcings = read_forcings(args.forcings) if args.forcings else None
    if forcings is not None:
        _include_forcings(settings, forcings)
    res = settings["resolution"]
    check_memory("--resolution", res, BYTES_PER_POINT * float(res) ** 2, "the charts")
    check_out_dir(args.out, "mathieu", signature=SIGNATURE)
    return settings, forcings


def run(args) -> int:
    """Compute, write and check the charts; 0 if the boundaries match scipy to 1e-5."""
    from ocp.figures.charts import hill_chart_figure, hill_forcings_figure, mathieu_chart_figure

    settings, forcings = check(args)
    with ResultFolder(args.out, "mathieu", signature=SIGNATURE) as folder:
        out = folder.path
        omega0, _ = natural_frequency(constant_length_model(settings["length_m"],
                                                            g=settings["g_m_s2"]))
        start = time.perf_counter()
        mathieu, hill = chart_frames(settings)
        chart_s = time.perf_counter() - start
        boundaries = boundary_frame(settings)
        error = _boundary_error(boundaries)
        write_csv(out / "mathieu_chart.csv", mathieu)
        write_csv(out / "hill_chart.csv", hill)
        write_csv(out / "tongue_boundaries.csv", boundaries)
        save_figure(out / "mathieu_chart.png", mathieu_chart_figure(mathieu, boundaries))
        save_figure(out / "hill_chart.png", hill_chart_figure(hill, boundaries, omega0))
        if forcings is not None:
            zoom = zoom_frame(settings, forcings)
            write_csv(out / "forcings.csv", forcings)
            write_csv(out / "forcings_placed.csv", _place(forcings))
            write_csv(out / "hill_zoom_chart.csv", zoom)
            save_figure(out / "hill_chart_forcings.png",
                        hill_forcings_figure(hill, boundaries, forcings, omega0, zoom))
        ok = error <= MAX_BOUNDARY_ERROR
        config, timing = split_timings({
            **settings, "omega0_rad_s": omega0, "omega0_source": "control.damp of the "
            "constant-length model (models.linear)",
            "forcings": "forcings.csv" if forcings is not None else None,
            "chart_seconds": chart_s, "max_boundary_error_vs_scipy": error,
            "boundary_check_passed": ok})
        write_json(out / "mathieu_config.json", config)
        write_json(out / "mathieu_timing.json", timing)
    _LOG.info("mathieu: charts %.2f s, boundary error vs scipy %.2e -> %s", chart_s, error,
              args.out)
    return 0 if ok else 1
