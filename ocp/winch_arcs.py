"""The winch's switching-time stage: the mesh optimum's arcs, with their durations free.

With a finite a_max (m/s^2) the control is the cable's acceleration a = r'' and the mesh
stage (:mod:`ocp.winch`) places every switch of a on a node. Its optimum is made of

- bang arcs, a = +a_max or a = -a_max (the ramps of the paper's impulses),
- arcs of a = 0: a plateau at a speed bound, or a coast with u inside its bounds,
- and, where the exact tension ``g cos theta + r omega^2 - a`` or IPOPT's slack leaves a
  inside its bounds for longer, pieces of free a.

:func:`winch_pieces` reads that structure from the mesh solution (a short run of
intermediate a between two arcs is a switch that fell inside an interval, split keeping
the arcs' change of speed; a short run between two arcs of the same a is absorbed by them);
:func:`solve_winch_switching` fixes the sequence and solves for the durations of the bang
and a = 0 arcs (each >= 0, summing to T) and the a of the free pieces (their durations
held). Each piece is integrated by classical RK4 in steps of about
:data:`RK4_STEP` (the step scaled with the piece's duration), by multiple shooting every
:data:`SEGMENT_STEPS` steps; every bound of the problem is imposed at every RK4 node, the
exact tension with the piece's own a (both sides of a switch are bounded). u is linear on
a piece, so its bounds at the segment ends hold on the whole piece.

The answer is re-simulated by DOP853 (:func:`ocp.winch.verify_winch`) like the mesh
stage's, and :func:`ocp.winch.winch_optimum` keeps it only when it verifies and its
re-simulated gain is at least the mesh stage's. Its certificate is
:mod:`ocp.winch_certificate`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from models.dynamics import angular_energy, tension, winch_rhs
from ocp.arcs import Arc
from ocp.certificate import ACTIVE_TOLERANCE
from ocp.collocation import ipopt_options
from ocp.declaration import FINAL, declare
from ocp.problem import Problem
from ocp.winch import NW, TENSION_MARGIN, WinchResult, verify_winch

__all__ = ["winch_pieces", "solve_winch_switching", "WinchSwitching", "RK4_STEP",
           "SEGMENT_STEPS", "LEVEL_TOLERANCE"]

RK4_STEP = 0.005
"""Target RK4 step, s. Measured on the default problem at a_max = 10 m/s^2 (60 s, about
12 000 steps): the NLP's gain and its DOP853 re-simulation agree to 2.3e-9 relative
(inside the verification's 1e-6), the exact tension stays >= 0.0198 m/s^2 between the
nodes, and the stage takes 71 s of CPU. At 0.01 s the same stage took 40 s for 80.954088
(against 80.953245, both verified), but on the 4-s test problem of tests/test_winch_arcs.py
(cable down to 0.58 m) its answer re-simulated 1e-4 lower than at 0.005 s."""

SEGMENT_STEPS = 8
"""RK4 steps between two shooting nodes (the states there are decision variables)."""

LEVEL_TOLERANCE = 1e-3
"""A mesh interval's a counts as +a_max, -a_max or 0 within this fraction of a_max."""

LONGEST_STEP = 1.5
"""A piece's duration may grow to this many times its RK4 steps' target length."""

SWITCHING_IPOPT = {"mumps_scaling": 0, "tol": 1e-8, "mu_init": 1e-4}
"""IPOPT options of the stage's NLP (as :data:`ocp.arcs.SWITCHING_IPOPT`, and its start is
already near an optimum, which a small initial barrier keeps)."""


def winch_pieces(t: np.ndarray, a: np.ndarray, a_max: float,
                 riding: np.ndarray | None = None,
                 tolerance: float = LEVEL_TOLERANCE) -> list[Arc]:
    """The arcs of the mesh solution's acceleration ``a[k]`` on ``[t[k], t[k+1])``.

    Runs of intervals at a level (+a_max, -a_max or 0, within ``tolerance`` a_max) merge
    into one arc whose duration is to be solved for. A single interval between two
    different levels whose a lies between them, and not ``riding`` the tension bound, is a
    switch that fell inside it: it is split between the two levels, keeping its change of
    speed (the first interval likewise, between the opposite bang and the next level).
    Every other interval is a free piece of its own, its duration held and its a to be
    solved for. Why not more: the other intermediate intervals of the winch's optimum are
    mostly where it rides the exact tension bound (measured on the default problem at
    10 m/s^2: let-out ramps at 7.0 and 2.1 m/s^2 instead of a_max, and dips of -0.14 m/s^2
    on the plateaus that keep the cable taut at the top of a swing); merged into a level,
    a start rolled out from those arcs broke the tension bound by 3.3 m/s^2 and IPOPT
    crawled from there.

    Returns
    -------
    list of Arc
        ``a`` the level on an arc, NaN on a free piece; ``u`` NaN (the speed is a state,
        set by the arcs before).
    """
    t, a = np.asarray(t, float), np.asarray(a, float)
    level = np.full(a.shape, np.nan)
    for value in (a_max, -a_max, 0.0):
        level[np.abs(a - value) <= tolerance * a_max] = value
    riding = np.zeros(a.size, bool) if riding is None else np.asarray(riding, bool)
    out: list[Arc] = []
    for k, value in enumerate(level):
        after = level[k + 1] if k + 1 < a.size else math.nan
        before = out[-1].a if out else -math.copysign(a_max, after)
        if math.isnan(value) and not riding[k] and not math.isnan(after) and \
                not math.isnan(before) and before != after and \
                min(before, after) <= a[k] <= max(before, after):
            split = t[k] + (a[k] - after) / (before - after) * (t[k + 1] - t[k])
            out = _extended(out, Arc(float(t[k]), float(split - t[k]), math.nan, before))
            out.append(Arc(float(split), float(t[k + 1] - split), math.nan, after))
            continue
        out = _extended(out, Arc(float(t[k]), float(t[k + 1] - t[k]), math.nan,
                                 float(value)))
    return [arc for arc in out if arc.duration > 0.0]


def _extended(out: list[Arc], arc: Arc) -> list[Arc]:
    """``out`` with ``arc`` appended, merged into the last arc when both have the same
    level."""
    if out and not math.isnan(arc.a) and out[-1].a == arc.a:
        out[-1] = Arc(out[-1].start, arc.end - out[-1].start, math.nan, arc.a)
    else:
        out.append(arc)
    return out


RIDING = 0.5
"""m/s^2: a mesh interval whose exact tension at one of its ends is within this of the NLP's
bound (``min_tension + TENSION_MARGIN``) rides the tension bound (:func:`riding_tension`)."""


def riding_tension(problem: Problem, x: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Which mesh intervals ride the exact tension bound, from the states at the nodes
    (4, N + 1) and each interval's a (N,): there a is set by the state
    (``g cos theta + r omega^2 - bound``), and a split into levels would break the bound."""
    if not problem.limits.taut:
        return np.zeros(np.size(a), bool)
    g, bound = problem.pendulum.g, problem.limits.min_tension + TENSION_MARGIN
    ends = [tension(x[0, k], x[1, k], x[2, k], a, g=g) for k in (slice(None, -1), slice(1, None))]
    return np.minimum(*ends) <= bound + RIDING


@dataclass(frozen=True)
class WinchSwitching:
    """The stage's answer, re-simulated, and what its certificate needs.

    Attributes
    ----------
    result : WinchResult
        Nodes at the arcs' ends, u there, a per arc, the DOP853 verification.
    pieces : tuple of Arc
        The solved arcs (start, duration, u at the start, a).
    multipliers : dict of str to ndarray
        ``times`` (s), ``rows`` (the constraint's name per multiplier) and ``jumps``
        (4, K): each active row's jump of the costates ``lambda(t-) - lambda(t+)``, gain
        per unit of the state, in the sense of maximising the gain; ``final`` (4,),
        lambda(T).
    """

    result: WinchResult
    pieces: tuple
    multipliers: dict


class _SwitchingNLP:
    """w = [d (P), a (P), X (4 x (S + 1))]: the pieces' durations and accelerations, and the
    states at the shooting nodes (S segments in all)."""

    def __init__(self, problem: Problem, a_max: float, pieces: list[Arc],
                 ipopt_extra: dict | None = None) -> None:
        self.problem, self.a_max, self.pieces = problem, a_max, pieces
        self.ipopt_extra = ipopt_extra or {}
        self.d0 = np.array([p.duration for p in pieces])
        self.segments = np.maximum(1, np.ceil(self.d0 / (SEGMENT_STEPS * RK4_STEP))).astype(int)
        self.piece_of = np.repeat(np.arange(len(pieces)), self.segments)
        self.first = np.concatenate([[0], np.cumsum(self.segments)])
        self.p, self.s = len(pieces), int(self.segments.sum())
        self.size = 2 * self.p + NW * (self.s + 1)
        self._build()

    def _segment(self) -> ca.Function:
        pend = self.problem.pendulum
        f = winch_rhs(pend.g, damping=pend.damping, drag=pend.drag)
        x0, a, h = ca.SX.sym("x", NW), ca.SX.sym("a"), ca.SX.sym("h")
        x, nodes = x0, [x0]
        for _ in range(SEGMENT_STEPS):
            k1 = f(x, a)
            k2 = f(x + 0.5 * h * k1, a)
            k3 = f(x + 0.5 * h * k2, a)
            k4 = f(x + h * k3, a)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            nodes.append(x)
        nodes = ca.horzcat(*nodes)
        exact = tension(nodes[0, :], nodes[1, :], nodes[2, :], a, g=pend.g)
        return ca.Function("winch_segment", [x0, a, h],
                           [x, exact, nodes[0, :], nodes[2, :], ca.vec(nodes)])

    def _build(self) -> None:
        p, s, lim = self.p, self.s, self.problem.limits
        w = ca.MX.sym("w", self.size)
        d, a = w[:p], w[p:2 * p]
        x = ca.reshape(w[2 * p:], NW, s + 1)
        steps = ca.DM(self.segments[self.piece_of] * SEGMENT_STEPS)
        h = d[self.piece_of.tolist()] / steps
        out = self._segment().map(s)(x[:, :-1], a[self.piece_of.tolist()].T, h.T)
        self.node_states = ca.Function("node_states", [w], [out[4]])
        dec = declare(self.problem)
        rows = {"continuity": (ca.vec(x[:, 1:] - out[0]), 0.0, 0.0),
                "duration": (ca.sum1(d) - self.problem.horizon.duration, 0.0, 0.0)}
        if lim.taut:
            rows["tension"] = (ca.vec(out[1])[self.kept(True)],
                               lim.min_tension + TENSION_MARGIN, np.inf)
        # r'' = a: between two RK4 nodes r is at most a_max h^2 / 8 past the nearer one
        dip = self.a_max * (LONGEST_STEP * RK4_STEP) ** 2 / 8.0
        length = dec.bound("r")
        rows["length"] = (ca.vec(out[3])[self.kept(False)], length[0] + dip, length[1] - dip)
        rows["angle"] = (ca.vec(out[2])[self.kept(False)], *dec.bound("theta"))
        self.rows, self.offsets, parts, low, high, start = {}, {}, [], [], [], 0
        for name, (value, lo, hi) in rows.items():
            n = value.shape[0]
            self.offsets[name] = (start, start + n)
            parts.append(value)
            low.append(np.full(n, lo))
            high.append(np.full(n, hi))
            start += n
        self.lbg, self.ubg = np.concatenate(low), np.concatenate(high)
        pend = self.problem.pendulum
        final = x[:, -1]
        gain = angular_energy(final[0], final[1], final[2], pend.g) / pend.initial_energy
        self.gain = ca.Function("gain", [w], [gain])
        self.row_function = ca.Function("rows", [w], [ca.vertcat(*parts)])
        self.solver = ca.nlpsol("winch_switching", "ipopt",
                                {"x": w, "f": -gain, "g": ca.vertcat(*parts)},
                                ipopt_options({**SWITCHING_IPOPT, **self.ipopt_extra}))

    def kept(self, per_piece: bool) -> list[int]:
        """The RK4 nodes (flat, segment by segment) whose rows are imposed: each node once
        (a segment's last node is the next one's first), except, for a row that depends on
        the piece's a (``per_piece``), a piece's last node, bounded on both sides. Repeated
        rows would make the active constraints' gradients dependent."""
        node = np.tile(np.arange(SEGMENT_STEPS + 1), self.s)
        segment = np.repeat(np.arange(self.s), SEGMENT_STEPS + 1)
        last = (self.first[1:] - 1) if per_piece else np.array([self.s - 1])
        keep = (node < SEGMENT_STEPS) | np.isin(segment, last)
        self.kept_nodes = getattr(self, "kept_nodes", {})
        self.kept_nodes[per_piece] = np.flatnonzero(keep)
        return np.flatnonzero(keep).tolist()

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Durations >= 0 (the free pieces' held), the fixed accelerations held and the
        free ones within a_max, x(0) fixed with u(0) = 0, the state bounds at every node and
        the final length's bounds."""
        p, s = self.p, self.s
        dec = declare(self.problem)
        lower, upper = np.full(self.size, -np.inf), np.full(self.size, np.inf)
        fixed_a = np.array([arc.a for arc in self.pieces])
        free = np.isnan(fixed_a)
        lower[:p] = np.where(free, self.d0, 0.0)
        upper[:p] = np.where(free, self.d0, LONGEST_STEP * RK4_STEP * SEGMENT_STEPS
                             * self.segments)
        lower[p:2 * p] = np.where(free, -self.a_max, fixed_a)
        upper[p:2 * p] = np.where(free, self.a_max, fixed_a)
        states = 2 * p + NW * np.arange(s + 1)
        for row, name in ((3, "u"),):  # theta and r: rows at every RK4 node
            lower[states + row], upper[states + row] = dec.bound(name)
        lower[states[0]:states[0] + NW] = upper[states[0]:states[0] + NW] = \
            [*self.problem.pendulum.initial_state, 0.0]
        for con in dec.of_kind(FINAL):
            if con.variable == "r":
                lower[states[-1] + 2] = max(lower[states[-1] + 2], con.low)
                upper[states[-1] + 2] = min(upper[states[-1] + 2], con.high)
        return lower, upper

    def start(self, a_free: np.ndarray) -> np.ndarray:
        """w of the pieces' own durations and accelerations (``a_free`` on the free
        pieces), the states rolled out by the NLP's own RK4."""
        a = np.where(np.isnan([arc.a for arc in self.pieces]), a_free,
                     [arc.a for arc in self.pieces])
        h = self.d0[self.piece_of] / (self.segments[self.piece_of] * SEGMENT_STEPS)
        roll = self._segment().mapaccum(self.s)
        x0 = np.array([*self.problem.pendulum.initial_state, 0.0])
        x = np.asarray(roll(x0, a[self.piece_of][None, :], h[None, :])[0])
        return np.concatenate([self.d0, a, x0, x.T.ravel()])

    def unpack(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Durations (P,), accelerations (P,), states at the shooting nodes (4, S + 1)."""
        p = self.p
        return w[:p], w[p:2 * p], w[2 * p:].reshape(self.s + 1, NW).T

    def node_times(self, d: np.ndarray) -> np.ndarray:
        """Times of every RK4 node of every segment, (S, SEGMENT_STEPS + 1), s."""
        start = np.concatenate([[0.0], np.cumsum(d)])[self.piece_of]
        h = d[self.piece_of] / (self.segments[self.piece_of] * SEGMENT_STEPS)
        within = np.arange(self.s) - self.first[self.piece_of]
        steps = within[:, None] * SEGMENT_STEPS + np.arange(SEGMENT_STEPS + 1)[None, :]
        return start[:, None] + h[:, None] * steps


def solve_winch_switching(problem: Problem, a_max: float, t: np.ndarray, a: np.ndarray,
                          x: np.ndarray, ipopt_extra: dict | None = None
                          ) -> WinchSwitching | None:
    """The exact switching times of the mesh solution's structure (``a[k]`` on
    ``[t[k], t[k+1])``, m/s^2), re-simulated; None under a stroke budget (its travel
    ``∫|u| dt`` is not made smooth here).

    Parameters
    ----------
    problem : Problem
        ``max_energy``, finite a_max.
    a_max : float
        m/s^2.
    t : ndarray, shape (N + 1,)
        The mesh stage's nodes, s.
    a : ndarray, shape (N,)
        Its accelerations, m/s^2.
    x : ndarray, shape (4, N + 1)
        Its states at the nodes (where it rides the tension bound, :func:`riding_tension`).
    ipopt_extra : dict, optional
        Merged over :data:`SWITCHING_IPOPT`.
    """
    if problem.limits.has_stroke_budget:
        return None
    started = time.perf_counter()
    pieces = winch_pieces(t, a, a_max, riding_tension(problem, x, a))
    nlp = _SwitchingNLP(problem, a_max, pieces, ipopt_extra)
    free_a = np.interp([arc.start + 0.5 * arc.duration for arc in pieces],
                       0.5 * (t[:-1] + t[1:]), a)
    lower, upper = nlp.bounds()
    w0 = np.clip(nlp.start(free_a), lower, upper)
    sol = nlp.solver(x0=w0, lbx=lower, ubx=upper, lbg=nlp.lbg, ubg=nlp.ubg)
    stats = nlp.solver.stats()
    w = np.asarray(sol["x"]).ravel()
    d, acc, x = nlp.unpack(w)
    keep = d > 1e-9  # arcs the NLP has no use for are dropped (their u is continuous)
    nodes = np.concatenate([[0.0], np.cumsum(d)])
    t_nodes = np.concatenate([[0.0], np.cumsum(d[keep])])
    t_nodes[-1] = problem.horizon.duration
    x_nodes = x[:, np.concatenate([nlp.first[:-1][keep], [nlp.s]])]
    result = verify_winch(problem, a_max, t_nodes, x_nodes[3], acc[keep],
                          gain=float(nlp.gain(w)), status=str(stats["return_status"]),
                          success=bool(stats["success"]),
                          iterations=int(stats.get("iter_count", -1)),
                          solve_time_s=time.perf_counter() - started, x=x_nodes)
    solved = tuple(Arc(float(t0), float(h), float(u0), float(a0)) for t0, h, u0, a0 in
                   zip(nodes[:-1][keep], d[keep], x_nodes[3, :-1], acc[keep], strict=True))
    return WinchSwitching(result, solved, _multipliers(nlp, w, sol, d))


def _multipliers(nlp: _SwitchingNLP, w: np.ndarray, sol: dict, d: np.ndarray) -> dict:
    """The costates' jumps at the active path rows (within
    :data:`ocp.certificate.ACTIVE_TOLERANCE` of a bound) and lambda(T), from the NLP's
    multipliers (IPOPT minimises -gain, so a maximiser's multiplier is minus IPOPT's)."""
    lam_g = -np.asarray(sol["lam_g"]).ravel()
    lam_x = -np.asarray(sol["lam_x"]).ravel()
    times = nlp.node_times(d)
    rows = np.asarray(nlp.row_function(w)).ravel()
    states = np.asarray(nlp.node_states(w)).reshape(SEGMENT_STEPS + 1, NW, nlp.s) \
        .transpose(1, 2, 0)  # (state, segment, node)
    out_t, out_rows, out_j = [], [], []
    pend = nlp.problem.pendulum
    x = nlp.unpack(w)[2]
    for name in ("tension", "length", "angle"):
        if name not in nlp.offsets:
            continue
        lo, hi = nlp.offsets[name]
        nu = np.zeros(nlp.s * (SEGMENT_STEPS + 1))
        slack = np.minimum(rows[lo:hi] - nlp.lbg[lo:hi], nlp.ubg[lo:hi] - rows[lo:hi])
        nu[nlp.kept_nodes[name == "tension"]] = np.where(slack <= ACTIVE_TOLERANCE,
                                                         lam_g[lo:hi], 0.0)
        nu = nu.reshape(nlp.s, SEGMENT_STEPS + 1)
        active = np.abs(nu) > 0.0
        for seg, k in zip(*np.nonzero(active), strict=True):
            out_t.append(times[seg, k])
            out_rows.append(name)
            out_j.append(nu[seg, k] * _row_gradient(name, states[:, seg, k], pend.g))
    final = x[:, -1]
    grad_gain = _gain_gradient(final, pend.g) / pend.initial_energy
    grad_gain[2] += lam_x[2 * nlp.p + NW * nlp.s + 2]
    return {"times": np.asarray(out_t), "rows": out_rows,
            "jumps": np.asarray(out_j).T if out_j else np.zeros((NW, 0)),
            "final": grad_gain}


def _row_gradient(name: str, x: np.ndarray, g: float) -> np.ndarray:
    """d(row)/d(theta, omega, r, u) at the state ``x``: the tension (its ``- a`` does not
    depend on the state), the length or the angle."""
    theta, omega, r, _ = x
    if name == "tension":
        return np.array([-g * math.sin(theta), 2.0 * r * omega, omega**2, 0.0])
    return np.array([0.0, 0.0, 1.0, 0.0]) if name == "length" else np.eye(NW)[0]


def _gain_gradient(x: np.ndarray, g: float) -> np.ndarray:
    """dE/d(theta, omega, r, u) of the angular energy, J/kg per unit of each state."""
    theta, omega, r, _ = x
    return np.array([g * r * math.sin(theta), r**2 * omega,
                     2.0 * g * math.sin(0.5 * theta) ** 2 + r * omega**2, 0.0])
