"""Exact switching times: the mesh solution's structure, with the arc durations free.

On a uniform mesh u is piecewise constant and every switch of a bang-bang control falls on
a node, so the optimum moves with the mesh (1.7 % from N = 400 to 800 for one fixed
optimum). Once the mesh stage has found the structure, it
is made exact here:

1. :func:`arcs_from_control` merges the mesh intervals into arcs: runs of u at
   ``-pull_speed``, at ``+let_speed``, and (under a stroke budget) at 0. A short run of
   intermediate values between two arcs of different speeds is a switch that fell inside
   an interval and is split between them, keeping the cable travel; longer runs are
   interior arcs (a path constraint, or a singular arc) and keep a free u on their own
   sub-mesh.
2. :func:`switching_grid` gives each arc its own collocation sub-mesh, scaled by its
   duration, a decision variable (durations >= 0, summing to T). An arc in which the
   swing turns (omega = 0) while the tension or the angle is close to its bound is split
   there, with ``omega = 0`` imposed at the split node: between jumps of u the tension
   ``g cos(theta) + r omega^2`` and ``|theta|`` are extreme exactly at the turning points
   (d/dt of the tension is ``-3 omega (g sin(theta) + u omega)``), so imposing the bounds
   at the collocation points and these nodes holds them on the whole arc.
3. :func:`solve_switching_times` solves that NLP (every constraint of the problem, as
   declared) from the mesh solution's structure.

This is switching-time optimisation (e.g. Gerdts, *Optimal Control of ODEs and DAEs*,
2012, sec. 7.3); it takes the mesh out of the answer.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ocp.collocation import Grid, Transcription
from ocp.declaration import Declaration
from ocp.guess import grid_average, simulated_guess
from ocp.problem import Collocation
from ocp.result import Run

__all__ = ["Arc", "arcs_from_control", "control_pieces", "merge_arcs", "drop_short_arcs",
           "SHORTEST_ARC", "switching_grid", "SwitchingTimes", "SwitchingSolution",
           "solve_switching_times", "BANG_TOLERANCE",
           "TRANSITION_INTERVALS", "SWITCHING_IPOPT"]

BANG_TOLERANCE = 1e-3
"""A mesh interval's u counts as at a bound (or at 0) within this fraction of the larger
speed bound (IPOPT's interior point leaves u a little inside its bounds)."""

SWITCHING_IPOPT = {"mumps_scaling": 0, "tol": 1e-7}
"""IPOPT options of the switching-time NLP.

- MUMPS's own scaling (the default, 77) makes it declare the KKT matrix of an arc longer
  than about 200 sub-intervals singular at the first iteration (measured: a 20-s arc of
  272 sub-intervals, "MUMPS returned INFO(1) = -10"); without it the same NLP converges in
  9 iterations. IPOPT's gradient-based NLP scaling stays on.
- At IPOPT's tolerance 1e-9 the default problem reaches its optimum within 30 iterations
  and then spends 80 more with the dual infeasibility bouncing around 1e-3 (degenerate
  turning-point constraints); at 1e-7 it stops after 53 iterations with the gain 1.7e-9
  (relative) from the 1e-9 answer. The constraint tolerance stays at 1e-9.

The straight path orders MUMPS by AMD on top of these (:data:`ocp.solve.STRAIGHT_IPOPT`)."""

TRANSITION_INTERVALS = 2
"""Runs of intermediate u at most this long, between arcs of different speeds, are a
switch that fell inside an interval."""


@dataclass(frozen=True)
class Arc:
    """A stretch of the horizon on which the cable speed is constant, or free.

    Attributes
    ----------
    start, duration : float
        s.
    u : float
        Cable speed at the arc's start, m/s; NaN on an interior arc, whose u is free.
    a : float
        Cable acceleration r'' on the arc, m/s^2, so that ``u(t) = u + a (t - start)``
        there; 0 when the winch's speed may jump (``limits``' ideal winch), as on every
        arc these stages make.
    """

    start: float
    duration: float
    u: float
    a: float = 0.0

    @property
    def end(self) -> float:
        """``start + duration``, s."""
        return self.start + self.duration

    @property
    def free(self) -> bool:
        """The cable speed is a free function of time on this arc."""
        return math.isnan(self.u)


def _speed_classes(u: np.ndarray, low: float, high: float, coast: bool,
                   tolerance: float) -> np.ndarray:
    """Each interval's speed if it sits at a bound (or at 0 with ``coast``), else NaN."""
    scale = tolerance * max(abs(low), abs(high), 1e-12)
    out = np.full(u.shape, np.nan)
    out[np.abs(u - low) <= scale] = low
    out[np.abs(u - high) <= scale] = high
    if coast:
        out[np.abs(u) <= scale] = 0.0
    return out


def merge_arcs(arcs: list[Arc], shortest: float = 0.0, tolerance: float = 0.0) -> list[Arc]:
    """Merge neighbours with the same speed (free arcs merge too; speeds within
    ``tolerance`` m/s count as the same, the longer arc's kept); drop arcs shorter than
    ``shortest`` s, giving their time to the previous arc."""
    merged: list[Arc] = []
    for arc in arcs:
        if merged and (arc.duration <= shortest or _same_speed(merged[-1].u, arc.u, tolerance)):
            last = merged[-1]
            speed = last.u if last.duration >= arc.duration or arc.duration <= shortest \
                else arc.u
            merged[-1] = Arc(last.start, arc.end - last.start, speed)
        else:
            merged.append(arc)
    if len(merged) > 1 and merged[0].duration <= shortest:
        first, second = merged[:2]
        merged[:2] = [Arc(first.start, second.end - first.start, second.u)]
    return merged


def control_pieces(t: np.ndarray, u: np.ndarray) -> list[Arc]:
    """The piecewise-constant control ``u`` on nodes ``t`` as the fewest arcs that hold it
    exactly: neighbouring intervals merge only where their speeds are equal, so an interior
    arc stays as the pieces the solver used, each with its own constant u.

    Re-simulated from the arcs' starts (and the last arc's end), the control is the one the
    verification re-simulated (:func:`ocp.verify.verify_control` on ``t``, ``u``).
    """
    t, u = np.asarray(t, dtype=float), np.asarray(u, dtype=float)
    pieces: list[Arc] = []
    first = 0
    for k in range(1, u.size + 1):
        if k == u.size or u[k] != u[first]:
            pieces.append(Arc(float(t[first]), float(t[k] - t[first]), float(u[first])))
            first = k
    return pieces


SHORTEST_ARC = 1e-6
"""Arcs at most this long, s, are merged into a neighbour before a result is reported
(:func:`drop_short_arcs`): the switching-time NLP leaves some arcs it has no use for at a
duration of ~1e-9 s instead of zero, and one of 1e-6 s at the largest speed difference
(1.2 m/s by default) moves the cable by 1.2e-6 m, the verification's constraint tolerance;
drawn, such an arc is a needle in u that carries no physics."""


def drop_short_arcs(t: np.ndarray, u: np.ndarray, x: np.ndarray, arcs,
                    shortest: float = SHORTEST_ARC):
    """The solution with every arc of at most ``shortest`` s merged into a neighbour.

    The previous arc takes the short arc's time (the next one if it is the first), as in
    :func:`merge_arcs`, and the nodes inside the short arc are removed, so that the nodes,
    the speeds and the arcs describe the same control.

    Parameters
    ----------
    t : ndarray, shape (M + 1,)
        Nodes, s (every arc starts and ends on one).
    u : ndarray, shape (M,)
        Cable speed on each interval, m/s.
    x : ndarray, shape (3, M + 1)
        States at the nodes.
    arcs : sequence of Arc

    Returns
    -------
    t, u, x, arcs
        The same, without the short arcs (the inputs themselves when there are none).
    """
    arcs = list(arcs)
    short = [i for i, arc in enumerate(arcs) if arc.duration <= shortest]
    if not short or len(arcs) < 2:
        return t, u, x, tuple(arcs)
    drop_nodes, drop_intervals = [], []
    for i in short:
        first = int(np.argmin(np.abs(t - arcs[i].start)))
        last = int(np.argmin(np.abs(t - arcs[i].end)))
        drop_intervals += range(first, last)
        # merged backwards the previous arc runs on to the short arc's end; the first arc
        # is merged forwards, so its start node stays
        drop_nodes += range(first + 1, last + 1) if i == 0 else range(first, last)
    keep = np.setdiff1d(np.arange(t.size), drop_nodes)
    x = np.asarray(x)
    speeds = np.delete(u, drop_intervals)
    return t[keep], speeds, x[:, keep], tuple(merge_arcs(arcs, shortest=shortest))


def _same_speed(a: float, b: float, tolerance: float = 0.0) -> bool:
    return (math.isnan(a) and math.isnan(b)) or abs(a - b) <= tolerance


def _runs(t: np.ndarray, classes: np.ndarray) -> list[Arc]:
    """``merge_arcs`` of one arc per interval at its speed class (NaN: free), computed on
    the arrays when no interval is empty (a programme's play-out has tens of thousands of
    steps: measured 0.24 s as a list of arcs on the 40-swing horizon sweep's plan), with
    the same floating-point sums."""
    lengths = t[1:] - t[:-1]
    if classes.size == 0 or np.any(lengths <= 0.0):
        return merge_arcs([Arc(t[k], t[k + 1] - t[k], c) for k, c in enumerate(classes)])
    same = (classes[1:] == classes[:-1]) | (np.isnan(classes[1:]) & np.isnan(classes[:-1]))
    firsts = np.concatenate([[0], np.flatnonzero(~same) + 1])
    lasts = np.concatenate([firsts[1:] - 1, [classes.size - 1]])
    # a run of one interval keeps its length; a longer one runs to its last arc's end
    ends = t[lasts] + lengths[lasts]
    durations = np.where(firsts == lasts, lengths[firsts], ends - t[firsts])
    return [Arc(t[a], d, c) for a, d, c in zip(firsts, durations, classes[firsts],
                                                 strict=True)]


def arcs_from_control(t: np.ndarray, u: np.ndarray, speed_bounds: tuple[float, float],
                      coast: bool, tolerance: float = BANG_TOLERANCE) -> list[Arc]:
    """The arcs of a piecewise-constant control.

    Parameters
    ----------
    t : ndarray, shape (M + 1,)
        Nodes, s; ``u[k]`` holds on ``[t[k], t[k+1])``.
    u : ndarray, shape (M,)
        Cable speed, m/s.
    speed_bounds : (float, float)
        ``(-pull_speed, let_speed)``, m/s.
    coast : bool
        u = 0 is an arc of its own (under a stroke budget).
    tolerance : float
        See :data:`BANG_TOLERANCE`.
    """
    t, u = np.asarray(t, float), np.asarray(u, float)
    runs = _runs(t, _speed_classes(u, *speed_bounds, coast, tolerance))
    out: list[Arc] = []
    for i, arc in enumerate(runs):
        inside = (t[:-1] >= arc.start - 1e-12) & (t[:-1] < arc.end - 1e-12)
        if arc.free and 0 < i < len(runs) - 1 and np.count_nonzero(inside) <= \
                TRANSITION_INTERVALS and not _same_speed(runs[i - 1].u, runs[i + 1].u):
            before, after = runs[i - 1].u, runs[i + 1].u
            mean = grid_average(t, u, np.array([arc.start, arc.end]))[0]
            share = (after - mean) / (after - before)  # time at `before` keeps the travel
            if 0.0 <= share <= 1.0:
                split = arc.start + share * arc.duration
                out[-1] = Arc(out[-1].start, split - out[-1].start, before)
                out.append(Arc(split, arc.end - split, after))
                continue
        out.append(arc)
    return merge_arcs(out)


@dataclass(frozen=True)
class SwitchingTimes:
    """The switching-time stage's method: each arc on its own collocation sub-mesh.

    An arc gets ``intervals_per_swing`` sub-intervals per small-angle swing period at its
    shortest cable length, and at least ``min_intervals``.

    The defaults are measured on the default problem's optimum (32 arcs, 24 turning
    points; see BENCH.md's mesh table): with Radau degree 5 and 10 sub-intervals per swing
    (about 0.3 s at the optimum's shortest cable, 2 m) the NLP's gain agrees with the
    re-simulation to 1.4e-8, halving every sub-interval moves it by 1.3e-9, Legendre gives
    the same gain to 1e-9, and IPOPT takes about 30 iterations. Degree 3 needs about four
    times as many sub-intervals for the same accuracy, and IPOPT twice as many iterations.

    ``winch`` (with a finite ``limits.max_acceleration``) also runs the winch's own
    switching-time stage (:mod:`ocp.winch_arcs`) after its mesh stage, and its certificate
    (:mod:`ocp.winch_certificate`). It is off by default for its cost: 69-92 s of CPU on
    the default problem at N = 400 and a_max 5-50 m/s^2, where the rest of the solve
    takes about 10 s, for gains 0.3-1.2 % above the mesh stage's
    (``python -m benchmarks.bench_rig --part winch-switching``).
    """

    scheme: str | None = None
    degree: int = 5
    intervals_per_swing: float = 10.0
    min_intervals: int = 2
    winch: bool = False

    def for_mesh(self, method: Collocation) -> SwitchingTimes:
        """These sub-meshes, in the mesh stage's collocation scheme unless one is set."""
        return self if self.scheme is not None else replace(self, scheme=method.scheme)

    def coarsened(self) -> SwitchingTimes:
        """Sub-meshes half as fine (at least ``min_intervals`` each): the first pass of a
        solve straight from a start, whose structure is still far from its optimum."""
        return replace(self, intervals_per_swing=0.5 * self.intervals_per_swing)

    def refined(self) -> SwitchingTimes:
        """Every sub-mesh twice as fine."""
        return replace(self, intervals_per_swing=2 * self.intervals_per_swing,
                       min_intervals=2 * self.min_intervals)

    def intervals(self, duration: float, period: float) -> int:
        """Sub-intervals of an arc of ``duration`` on which the motion's shortest time scale
        is ``period`` (s; see :func:`switching_grid`)."""
        return max(self.min_intervals, math.ceil(duration * self.intervals_per_swing / period))

    def longest_interval(self, period: float) -> float:
        """The longest a sub-interval may grow while its arc's duration is solved for: 1.5
        times the target (measured: without a bound, a coasting arc of a budgeted problem
        stretched from 0.2 s to several seconds on its two sub-intervals, and the NLP's gain
        ran 3.4 % above its re-simulation)."""
        return 1.5 * period / self.intervals_per_swing

    @property
    def collocation(self) -> Collocation:
        """Scheme (Radau if unset) and degree as a :class:`Collocation` (its interval count
        is unused: the grid is the arcs'; 8 is the least a method may have)."""
        return Collocation(self.scheme or "radau", self.degree, 8)


def switching_grid(arcs: list[Arc], turning_times, method: SwitchingTimes, motion,
                   g: float) -> Grid:
    """The grid of the switching-time NLP: one free-duration segment per arc, each arc cut
    at the given turning times (``omega = 0`` imposed at the cut).

    ``motion`` is ``(t, r, omega)`` along the starting solution (s, m, rad/s). On each arc
    the motion's time scale is the small-angle period at its shortest cable,
    ``2 pi sqrt(r/g)``, or ``2 pi / |omega|`` where the mass whirls faster (a rod going
    round); it sets the arc's sub-mesh (:meth:`SwitchingTimes.intervals`).
    """
    t_r, r, omega = (np.asarray(a, float) for a in motion)
    intervals, durations, speeds, turning, longest = [], [], [], [], []
    turning_times = np.sort(np.asarray(turning_times, float))
    for arc in arcs:
        inside = turning_times[(turning_times > arc.start) & (turning_times < arc.end)]
        cuts = np.concatenate([[arc.start], inside, [arc.end]])
        on_arc = (t_r >= arc.start) & (t_r <= arc.end)
        ends = [arc.start, arc.end]
        shortest = np.min(np.concatenate([r[on_arc], np.interp(ends, t_r, r)]))
        fastest = np.max(np.abs(np.concatenate([omega[on_arc], np.interp(ends, t_r, omega)])))
        period = min(2 * math.pi * math.sqrt(shortest / g),
                     2 * math.pi / max(fastest, 1e-12))
        for k, (a, b) in enumerate(zip(cuts[:-1], cuts[1:], strict=True)):
            if k > 0:
                turning.append(int(sum(intervals)))
            intervals.append(method.intervals(b - a, period))
            durations.append(b - a)
            speeds.append(arc.u)
            longest.append(method.longest_interval(period))
    return Grid(tuple(intervals), tuple(durations), tuple(speeds), free_durations=True,
                turning_nodes=tuple(turning), longest_intervals=tuple(longest))


@dataclass(frozen=True)
class SwitchingSolution:
    """The switching-time NLP and its solution.

    Attributes
    ----------
    run : Run
        The IPOPT run (stage ``"arcs"``).
    transcription : Transcription
        Its NLP (end states stored apart, so that :meth:`Transcription.costates` works).
    arcs : tuple of Arc
        The solved arcs, u constant on each (interior arcs cut into their sub-intervals,
        equal neighbours merged).
    t : ndarray, shape (M + 1,)
        Sub-mesh nodes, s.
    u : ndarray, shape (M,)
        Cable speed on each sub-interval, m/s.
    build_time_s, solve_time_s : float
    verification : Verification or None
        Its re-simulation (:func:`ocp.verify.verify_control`), once made, so that it is
        made once.
    """

    run: Run
    transcription: Transcription
    arcs: tuple[Arc, ...]
    t: np.ndarray
    u: np.ndarray
    build_time_s: float
    solve_time_s: float
    verification: object = field(default=None, repr=False, compare=False)

    @property
    def stretched(self) -> bool:
        """Some arc's sub-intervals grew to their bound: the arc wants more of them."""
        grid = self.transcription.grid
        if not grid.longest_intervals:
            return False
        h = self.transcription.unpack(self.run.w)["h"]
        longest = np.asarray(grid.longest_intervals)[grid.segment_of_interval]
        return bool(np.any(h >= longest * (1 - 1e-6)))

    @property
    def switch_times(self) -> np.ndarray:
        """Times where u jumps, s."""
        return np.array([arc.start for arc in self.arcs[1:]])


def solve_switching_times(declaration: Declaration, t: np.ndarray, u: np.ndarray,
                          x: np.ndarray, turning_times=(), method: SwitchingTimes | None = None,
                          ipopt_options: dict | None = None,
                          label: str = "switching times") -> SwitchingSolution:
    """Solve for the exact switching times of the structure of ``u``.

    Parameters
    ----------
    declaration : Declaration
    t : ndarray, shape (M + 1,)
        Nodes of the control to start from (a mesh solution), s.
    u : ndarray, shape (M,)
        Its cable speed per interval, m/s.
    x : ndarray, shape (3, M + 1)
        Its states at the nodes, ``theta, omega, r`` (set the sub-meshes).
    turning_times : array_like
        Times (s) at which to cut an arc and impose omega = 0 (see the module docstring).
    method : SwitchingTimes, optional
    ipopt_options : dict, optional
        Merged over :data:`SWITCHING_IPOPT`.
    label : str
        The run's label.
    """
    started = time.perf_counter()
    method = method or SwitchingTimes()
    coast = declaration.has_stroke_budget
    arcs = arcs_from_control(t, u, declaration.speed_bounds, coast)
    _, omega, r = x
    grid = switching_grid(arcs, turning_times, method, (t, r, omega), declaration.g)
    tr = Transcription(declaration, method.collocation, grid,
                       {**SWITCHING_IPOPT, **(ipopt_options or {})}, store_end_states=True)
    nodes = grid.nodes()
    guess_u = np.where(np.isnan(grid.fixed_speeds), grid_average(t, u, nodes), grid.fixed_speeds)
    w0 = simulated_guess(tr, guess_u, durations=np.asarray(grid.durations))
    built = time.perf_counter()
    run = tr.solve(w0, label=label, stage="arcs")
    values = tr.unpack(run.w)
    solved = [Arc(a, h, v) for a, h, v in zip(values["t"][:-1], values["h"], values["u"],
                                              strict=True)]
    low, high = declaration.speed_bounds
    arcs = merge_arcs(solved, shortest=1e-9,
                      tolerance=BANG_TOLERANCE * max(abs(low), abs(high)))
    return SwitchingSolution(run, tr, tuple(arcs), values["t"], values["u"],
                             built - started, time.perf_counter() - built)
