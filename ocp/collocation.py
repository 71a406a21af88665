"""Direct collocation in CasADi: one builder for every optimal-control problem of the study.

The builder reads a :class:`ocp.declaration.Declaration` (dynamics, objective, constraints
declared once) and a :class:`Grid` (how the horizon is cut), and makes the NLP in a fixed
sequence of small steps:

1. collocation coefficients for the scheme and degree (:func:`collocation_coefficients`);
2. one interval's equations as a named CasADi Function of the interval's length, mapped
   over all intervals (:func:`interval_function`); the dynamics come from
   :func:`models.dynamics.pendulum_rhs`;
3. the decision vector, laid out interval by interval so that the KKT matrix is banded
   (:class:`Layout`), segment durations last;
4. constraint rows, each appended together with its bounds under its name
   (:class:`_Rows`, so rows and bounds can never disagree by position), variable bounds
   from the declaration, the objective, and IPOPT (:class:`Transcription`).

Three configurations of the same builder:

- the mesh stage: one segment of N equal intervals over the horizon, the cable speed free
  on each interval (:meth:`Grid.uniform`);
- the switching-time stage (:mod:`ocp.arcs`): one segment per arc, its duration a
  decision variable, its cable speed fixed at a bound (or free on each interval of an
  interior arc), with ``omega = 0`` imposed at the nodes that split an arc at a turning
  point;
- the periodic swing of :mod:`ocp.periodic` (dimensionless, its own declaration).

The interval Function is SX; the NLP is an MX graph over its ``map``, so building the NLP
(derivatives included) costs about the same at any N, while each evaluation runs the
compiled SX kernel once per interval. Measured at N = 400: building 0.1 s (MX) against
0.46 s (SX fully expanded), with about the same time per IPOPT iteration on the default
problem. Larger NLPs solved from many starts gain by the expansion (``expand``): the
straight path's coarse multi-start is expanded (:data:`ocp.solve.RANKING_IPOPT`); the mesh
stage's stays a graph, since expanded its sums are taken in another order, which moved the
held-out p15's multi-start optimum at round-off (the switching stage from it fell to
6.492222 from 6.661514). The switching-time NLPs stay graphs too: expanded, the 40-swing
horizon sweep's took 0.50 s instead of 0.83 s per solve but 1.8-2.8 s instead of 0.27 s to
build.
"""

from __future__ import annotations

import ctypes
import math
import os
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from models.dynamics import angular_energy, pendulum_rhs
from ocp.declaration import FINAL, INTEGRAL, PATH, Declaration
from ocp.layout import NX, STATE_NAMES, Layout
from ocp.problem import Collocation
from ocp.result import Run

__all__ = ["collocation_coefficients", "interval_function", "Grid", "Layout",
           "Transcription", "IPOPT_DEFAULTS", "ipopt_options"]

IPOPT_DEFAULTS = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                  "ipopt.tol": 1e-9, "ipopt.constr_viol_tol": 1e-9, "ipopt.max_iter": 1000,
                  "ipopt.mu_init": 1e-3, "ipopt.nlp_scaling_method": "none"}
"""nlpsol options of every transcription (quiet; tight tolerances so that re-simulation
can verify; mu_init 1e-3, measured to find better optima than IPOPT's 0.1 from
structured guesses). Callers' options are merged over these.

IPOPT's gradient-based scaling is off: the objective is already E(T)/E(0), of order one,
but its gradient in theta grows as 1/theta(0) (E(0) ~ theta(0)^2), so that IPOPT would
shrink the objective against its barrier by a factor that depends on the release angle,
and the NLP it solves would change with theta(0) where the problem does not (small
angles: the dynamics are linear in theta). Measured (T 20 s, 100 intervals, default
limits): with the scaling, E(T)/E(0) = 2.6559 at theta(0) = 1e-3 against 2.7687 at 1e-2
(every start needing 85-110 iterations at 1e-3 against 16-38 at 1e-2); without it
2.76870, 2.76869, 2.76860 and 2.76870 at 1e-3, 1e-2, 3e-2 and 1e-4; the default problem
78.63976 either way."""


CASADI_BLAS = "libcasadi-tp-openblas.so.0"
"""The OpenBLAS that CasADi's IPOPT and MUMPS use (bundled with CasADi, apart from numpy's)."""


def one_blas_thread() -> bool:
    """Run CasADi's own OpenBLAS (:data:`CASADI_BLAS`) on one thread; False when this CasADi
    build has none (another BLAS, or not OpenBLAS: left as it is).

    Why: it starts with a thread per core, and the second thread competes with every other
    process (a sweep's other worker, the test suite's). Measured on the 40-swing
    horizon sweep after the 5-swing and the benchmark problem in the same process (load
    about 3): two BLAS threads 193 s of CPU in 150 s of wall and 686 IPOPT iterations, one
    thread 23.0 s and 626 iterations (the iterations of a solve alone in its process); the
    same sequence on another run took 23.6 s, 626 iterations, with two threads: with them,
    how MUMPS's sums are split, and so the iterations, depend on the machine's load."""
    path = os.path.join(os.path.dirname(ca.__file__), CASADI_BLAS)
    if not os.path.exists(path):
        return False
    try:
        ctypes.CDLL(path).openblas_set_num_threads(1)
    except (OSError, AttributeError):
        return False
    return True


one_blas_thread()


def ipopt_options(extra: dict | None = None) -> dict:
    """:data:`IPOPT_DEFAULTS` with ``extra`` merged over them (``ipopt.`` prefix optional)."""
    options = dict(IPOPT_DEFAULTS)
    for key, value in (extra or {}).items():
        name = key if key.startswith("ipopt.") or key == "print_time" else f"ipopt.{key}"
        options[name] = value
    return options


def collocation_coefficients(degree: int, scheme: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Collocation points and coefficients on the unit interval.

    Returns
    -------
    tau : ndarray, shape (d + 1,)
        0 followed by the d collocation points.
    C : ndarray, shape (d + 1, d)
        ``C[r, j]``: derivative at ``tau[j + 1]`` of the Lagrange basis polynomial r.
    D : ndarray, shape (d + 1,)
        Values of the basis polynomials at 1 (the interval's end state).

    Notes
    -----
    As in CasADi's ``direct_collocation.py`` example (Gillis & Andersson).
    """
    tau = np.append(0.0, ca.collocation_points(degree, scheme))
    C = np.zeros((degree + 1, degree))
    D = np.zeros(degree + 1)
    for r in range(degree + 1):
        basis = np.poly1d([1.0])
        for s in range(degree + 1):
            if s != r:
                basis *= np.poly1d([1.0, -tau[s]]) / (tau[r] - tau[s])
        D[r] = basis(1.0)
        C[r] = np.polyder(basis)(tau[1:])
    return tau, C, D


def interval_function(g: float, method: Collocation, damping: float = 0.0,
                      drag: float = 0.0) -> ca.Function:
    """One interval's collocation residuals and end state.

    ``interval(x0 (3), xc (3d, the d collocation states stacked), u, h) -> (residual (3d),
    x_end (3))``; the residual is ``sum_r C[r, j] x_r - h f(x_j, u)`` for each point j, with
    h the interval's length (s, or units of sqrt(r/g)) and f the swing with its damping
    (1/s) and drag (1/m).
    """
    d = method.degree
    _, C, D = collocation_coefficients(d, method.scheme)
    f = pendulum_rhs(g, damping=damping, drag=drag)
    x0, xc = ca.SX.sym("x0", NX), ca.SX.sym("xc", NX * d)
    u, h = ca.SX.sym("u"), ca.SX.sym("h")
    points = ca.horzcat(x0, ca.reshape(xc, NX, d))
    rates = ca.horzcat(*[f(x=points[:, j + 1], u=u)["xdot"] for j in range(d)])
    residual = ca.vec(points @ C - h * rates)
    return ca.Function("interval", [x0, xc, u, h], [residual, points @ D],
                       ["x0", "xc", "u", "h"], ["residual", "x_end"])


@dataclass(frozen=True)
class Grid:
    """How the horizon is cut: segments, each of equal intervals.

    Attributes
    ----------
    intervals : tuple of int
        Intervals of each segment.
    durations : tuple of float
        Each segment's duration; with ``free_durations`` only the initial guess.
    speeds : tuple of float
        Each segment's fixed cable speed, or NaN: free on each of its intervals.
    free_durations : bool
        The durations are decision variables (>= 0, summing to the horizon).
    turning_nodes : tuple of int
        Mesh nodes (0 .. total intervals) where ``omega = 0`` is imposed.
    longest_intervals : tuple of float
        With ``free_durations``, the longest an interval of each segment may become (so
        that a segment cannot stretch beyond what its intervals resolve); empty: the
        horizon.
    """

    intervals: tuple[int, ...]
    durations: tuple[float, ...]
    speeds: tuple[float, ...]
    free_durations: bool = False
    turning_nodes: tuple[int, ...] = field(default=())
    longest_intervals: tuple[float, ...] = field(default=())

    @classmethod
    def uniform(cls, duration: float, intervals: int, free_horizon: bool = False) -> Grid:
        """One segment of ``intervals`` equal intervals, cable speed free on each (with
        ``free_horizon``, their common length a decision variable: ``min_time``)."""
        return cls((intervals,), (duration,), (math.nan,), free_durations=free_horizon)

    @property
    def total_intervals(self) -> int:
        """Intervals of all segments together."""
        return int(sum(self.intervals))

    @property
    def segment_of_interval(self) -> np.ndarray:
        """Segment index of each interval, shape (M,)."""
        return np.repeat(np.arange(len(self.intervals)), self.intervals)

    def interval_lengths(self, durations=None) -> np.ndarray:
        """Length of each interval for the given segment durations (default: the grid's)."""
        durations = np.asarray(self.durations if durations is None else durations, float)
        return (durations / np.asarray(self.intervals))[self.segment_of_interval]

    def nodes(self, durations=None) -> np.ndarray:
        """Node times t_0 .. t_M."""
        return np.concatenate([[0.0], np.cumsum(self.interval_lengths(durations))])

    @property
    def fixed_speeds(self) -> np.ndarray:
        """Each interval's fixed cable speed, NaN where it is free, shape (M,)."""
        return np.asarray(self.speeds, float)[self.segment_of_interval]


class _Rows:
    """Constraint rows appended with their bounds, by name."""

    def __init__(self) -> None:
        self.expressions, self.low, self.high, self.slices = [], [], [], {}
        self._count = 0

    def add(self, name: str, expression, low, high) -> None:
        expression = ca.vec(expression)
        n = expression.shape[0]
        self.expressions.append(expression)
        self.low.append(np.broadcast_to(np.asarray(low, float), (n,)))
        self.high.append(np.broadcast_to(np.asarray(high, float), (n,)))
        self.slices[name] = slice(self._count, self._count + n)
        self._count += n


class Transcription:
    """The NLP of one declared problem on one grid, ready to solve from any initial guess.

    Parameters
    ----------
    declaration : Declaration
    method : Collocation
        Scheme and degree (and, without a ``grid``, the number of intervals).
    grid : Grid, optional
        Default: :meth:`Grid.uniform` over the horizon with ``method.intervals``.
    ipopt_options : dict, optional
        Extra IPOPT options (merged over :data:`IPOPT_DEFAULTS`).
    store_end_states : bool, optional
        Store every interval's end state apart, with continuity constraints whose
        multipliers estimate the costates. Default: shared (not stored) for Radau without a
        stroke budget on a fixed grid, stored otherwise.
    expand : bool, optional
        Expand the NLP's expression graph to scalar operations (CasADi's ``expand``): its
        derivatives evaluate faster for a longer build, which pays off on a large NLP
        solved from many starts (:data:`ocp.solve.RANKING_IPOPT`).
    """

    def __init__(self, declaration: Declaration, method: Collocation, grid: Grid | None = None,
                 ipopt_options: dict | None = None, store_end_states: bool | None = None,
                 expand: bool = False) -> None:
        self.declaration, self.method, self.expand = declaration, method, expand
        self.grid = grid or Grid.uniform(declaration.duration, method.intervals,
                                         free_horizon=declaration.free_horizon)
        controls = 2 if declaration.has_stroke_budget else 1
        if store_end_states is None:
            store_end_states = not (method.scheme == "radau" and controls == 1
                                    and not self.grid.free_durations)
        if method.scheme != "radau" and not store_end_states:
            raise ValueError("shared end states need Radau points")
        self.layout = Layout(self.grid.total_intervals, method.degree, controls,
                             shared_end=not store_end_states, timed=self.grid.free_durations)
        self._build(ipopt_options)

    # ------------------------------------------------------------------ building
    def _build(self, extra_options: dict | None) -> None:
        dec, lay, grid = self.declaration, self.layout, self.grid
        n, c = lay.intervals, lay.controls
        w = ca.MX.sym("w", lay.size)
        parts = lay.split(w)
        xc, u_split, x_next = parts["xc"], parts["u_split"], parts["x_next"]
        u = dec.speed_scale * (u_split[0, :] - u_split[1, :] if c == 2 else u_split)
        x = ca.horzcat(w[:NX], x_next[:, :-1])
        h = parts["h"] if lay.timed else ca.DM(grid.interval_lengths()).T
        t_next = parts.get("t")
        out = interval_function(dec.g, self.method, dec.damping, dec.drag).map(n)(
            x0=x, xc=xc, u=u, h=h)
        rows = _Rows()
        rows.add("collocation", out["residual"], 0.0, 0.0)
        if not lay.shared_end:
            rows.add("continuity", x_next - out["x_end"], 0.0, 0.0)
        self._path_rows(rows, xc, x_next, u)
        for con in dec.of_kind(INTEGRAL):  # |u| = u+ + u-, the only integrand known
            rows.add(con.name, ca.sum2(h * dec.speed_scale * ca.sum1(u_split)) / con.scale,
                     con.low / con.scale, con.high / con.scale)
        for con in dec.of_kind(FINAL):
            if con.variable is None:
                rows.add(con.name, con.value(*ca.vertsplit(x_next[:, -1]), u[-1]) / con.scale,
                         con.low / con.scale, con.high / con.scale)
        if lay.timed:
            rows.add("clock", t_next - ca.horzcat(0.0, t_next[:, :-1]) - h, 0.0, 0.0)
            inner = np.flatnonzero(np.diff(grid.segment_of_interval) == 0)  # same segment
            rows.add("equal intervals", h[:, list(inner + 1)] - h[:, list(inner)], 0.0, 0.0)
        if grid.turning_nodes:
            states = ca.horzcat(w[:NX], x_next)
            omega = STATE_NAMES.index("omega")
            rows.add("turning point", states[omega, list(grid.turning_nodes)], 0.0, 0.0)
        gain = angular_energy(*ca.vertsplit(x_next[:, -1]), dec.g) / dec.initial_energy
        value = self._objective_value(gain, h, u_split, t_next)
        objective = (-1.0 if dec.objective == "max_energy" else 1.0) * dec.objective_scale * (
            value - dec.objective_offset if dec.objective.endswith("energy") else value)
        self.solver = ca.nlpsol("pendulum_ocp", "ipopt",
                                {"x": w, "f": objective, "g": ca.vertcat(*rows.expressions)},
                                {**ipopt_options(extra_options), "expand": self.expand})
        self._gain = ca.Function("gain", [w], [gain, value], ["w"], ["gain", "objective"])
        self.rows = rows.slices
        self.bounds = {"lbx": self._variable_bounds(True), "ubx": self._variable_bounds(False),
                       "lbg": np.concatenate(rows.low), "ubg": np.concatenate(rows.high)}

    def _objective_value(self, gain, h, u_split, t_next):
        """The objective in its own unit: the gain E(T)/E(0) (``max_energy``,
        ``min_energy``), the cable travel ``∫|u| dt`` in m (``min_stroke``: u split into
        ``u+ - u-``) or the horizon T in s (``min_time``: the last node's time)."""
        dec = self.declaration
        if dec.objective == "min_stroke":
            return ca.sum2(h * dec.speed_scale * ca.sum1(u_split))
        if dec.objective == "min_time":
            return t_next[-1]
        return gain

    def _path_rows(self, rows: _Rows, xc, x_next, u) -> None:
        """General path constraints at every collocation state, and at the end states
        where these are not collocation points (Legendre)."""
        general = [con for con in self.declaration.of_kind(PATH) if con.variable is None]
        if not general:
            return
        d = self.method.degree
        points = ca.reshape(xc, NX, d * self.layout.intervals)  # interval by interval
        speeds = ca.vec(ca.repmat(u, d, 1)).T
        if self.method.scheme != "radau":
            points = ca.horzcat(points, x_next)
            speeds = ca.horzcat(speeds, u)
        for con in general:
            rows.add(con.name, con.value(points[0, :], points[1, :], points[2, :], speeds)
                     / con.scale, con.low / con.scale, con.high / con.scale)

    def _variable_bounds(self, lower: bool) -> np.ndarray:
        dec, lay, grid = self.declaration, self.layout, self.grid
        pick = 0 if lower else 1
        bounds = np.full(lay.size, -np.inf if lower else np.inf)
        bounds[:NX] = dec.initial_state
        for name in ("theta", "r"):
            bounds[lay.state_index(name)] = dec.bound(name)[pick]
        for con in dec.of_kind(FINAL):
            if con.variable is not None:
                index = lay.final_index(con.variable)
                bounds[index] = (max if lower else min)(bounds[index], (con.low, con.high)[pick])
        u_low, u_high = np.asarray(dec.speed_bounds) / dec.speed_scale
        fixed = grid.fixed_speeds / dec.speed_scale
        free = np.isnan(fixed)
        u_rows = lay.field_index("u_split")
        if lay.controls == 1:
            bounds[u_rows[0]] = np.where(free, (u_low, u_high)[pick], fixed)
        else:
            bounds[u_rows[0]] = np.where(free, (0.0, u_high)[pick], np.maximum(fixed, 0.0))
            bounds[u_rows[1]] = np.where(free, (0.0, -u_low)[pick], np.maximum(-fixed, 0.0))
        if lay.timed:
            h_rows, t_rows = lay.field_index("h")[0], lay.field_index("t")[0]
            longest = (np.asarray(grid.longest_intervals, float)[grid.segment_of_interval]
                       if grid.longest_intervals else dec.duration)
            bounds[h_rows] = 0.0 if lower else np.minimum(longest, dec.duration)
            bounds[t_rows] = 0.0 if lower else dec.duration
            if not dec.free_horizon:
                bounds[t_rows[-1]] = dec.duration  # t_M = T
        return bounds

    # ------------------------------------------------------------------ solving
    def solve(self, w0: np.ndarray, label: str = "", stage: str = "mesh") -> Run:
        """Run IPOPT from ``w0``; return the run with IPOPT's status and multipliers."""
        sol = self.solver(x0=w0, **self.bounds)
        stats = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        lam_g = np.asarray(sol["lam_g"]).ravel()
        return Run(label=label, stage=stage, intervals=self.layout.intervals,
                   gain=self.gain(w), objective_value=self.objective_value(w),
                   status=str(stats["return_status"]),
                   success=bool(stats["success"]), iterations=int(stats.get("iter_count", -1)),
                   swings=self.swings(w), w=w,
                   multipliers={name: lam_g[s] for name, s in self.rows.items()},
                   bound_multipliers=np.asarray(sol["lam_x"]).ravel())

    def unpack(self, w: np.ndarray) -> dict[str, np.ndarray]:
        """Named arrays in physical units: x (3, M+1), xc (3, d, M), u (M,), u_split,
        durations (segments), t (nodes, M+1), h (M,)."""
        values = self.layout.unpack(w)
        scale = self.declaration.speed_scale
        split = scale * values["u_split"]
        values.update(u_split=split, u=split[0] - split[1] if self.layout.controls == 2
                      else split[0])
        if not self.layout.timed:
            values.update(t=self.grid.nodes(), h=self.grid.interval_lengths())
        first = np.concatenate([[0], np.cumsum(self.grid.intervals)[:-1]])
        values["durations"] = values["h"][first] * np.asarray(self.grid.intervals)
        return values

    def pack(self, x: np.ndarray, xc: np.ndarray, u: np.ndarray,
             durations: np.ndarray | None = None) -> np.ndarray:
        """Decision vector from physical states, cable speeds (M,) and segment durations."""
        u = np.asarray(u, float) / self.declaration.speed_scale
        split = u[None, :] if self.layout.controls == 1 else np.vstack(
            [np.maximum(u, 0.0), np.maximum(-u, 0.0)])
        h = self.grid.interval_lengths(durations) if self.layout.timed else None
        return self.layout.pack(x, xc, split, h)

    def swings(self, w: np.ndarray) -> bool:
        """Whether the angular energy stays at most ``2 g r`` at every node of ``w`` (the
        pendulum swings back rather than going round)."""
        theta, omega, r = self.layout.unpack(w)["x"]
        g = self.declaration.g
        return bool(np.all(angular_energy(theta, omega, r, g) <= 2 * g * r))

    def gain(self, w: np.ndarray) -> float:
        """The NLP's E(T)/E(0) at ``w``."""
        return float(self._gain(w=w)["gain"])

    def objective_value(self, w: np.ndarray) -> float:
        """The NLP's objective at ``w`` in its own unit (see :meth:`_objective_value`)."""
        return float(self._gain(w=w)["objective"])

    @property
    def collocation_fractions(self) -> np.ndarray:
        """The collocation points as fractions of an interval, shape (d,)."""
        return collocation_coefficients(self.method.degree, self.method.scheme)[0][1:]

    def costates(self, run: Run) -> np.ndarray:
        """Costates at the nodes t_1 .. t_M, shape (3, M): the sensitivity of the gain to a
        jump of the state there, from the continuity constraints' multipliers.

        Notes
        -----
        Relaxing the continuity row ``x_{k+1} - x_end,k = 0`` to ``= delta`` lets the state
        jump by delta at t_{k+1}; the optimal NLP objective ``f`` then changes by
        ``-lam_g . delta`` (CasADi's Lagrangian is ``f + lam_g' g``), and ``f`` is
        ``-gain * objective_scale``. So ``lambda(t_{k+1}) = dgain/dx(t_{k+1}) =
        lam_g / objective_scale``, the costate of Pontryagin's principle for maximising
        the gain (Betts, *Practical Methods for Optimal Control*, 2nd ed., sec. 4.11).
        Under the other objectives ``f`` is ``+J * objective_scale`` (J the gain, the
        stroke or T to be minimised), so the same formula gives the costates of maximising
        ``-J``: for ``min_energy`` ``lambda(T) = -dE/dx / E(0)``, and the certificate's
        maximum rule holds unchanged (docs/MODEL.md §3.6).
        """
        if self.layout.shared_end:
            raise ValueError("costates need end states stored apart (store_end_states=True)")
        return run.multipliers["continuity"].reshape(self.layout.intervals, NX).T \
            / self.declaration.objective_scale
