"""scipy's DOP853 as ``solve_ivp`` runs it, compiled (numba), for piecewise-constant controls.

:func:`simulate_piecewise_constant_fast` takes the arguments of
:func:`models.reference.simulate_piecewise_constant` and returns the same
:class:`~models.reference.Trajectory`, computed the way scipy computes it:

- the step of ``scipy.integrate._ivp.rk.RungeKutta._step_impl`` (SAFETY 0.9, MIN_FACTOR
  0.2, MAX_FACTOR 10, error exponent -1/8, the minimum step of ten ulps of t), DOP853's
  error norm from its 5th- and 3rd-order estimates (E5, E3), the initial step of
  ``common.select_initial_step``, and the 7th-order dense output with its three extra
  stages and the D matrix;
- ``solve_ivp``'s handling of ``t_eval`` (samples taken on the dense output of the step
  that reaches them, the piece's last one included) and of events (a sign test at the ends
  of every step, then Brent's method on the dense output with ``xtol = rtol = 4 EPS``, as
  ``scipy.optimize.brentq``, whose C loop :func:`_brent_root` follows).

The coefficient arrays are scipy's own (``scipy.integrate._ivp.dop853_coefficients``, read
at import), and the sums run in the order of the BLAS calls scipy makes through numpy
(OpenBLAS's ``dgemv`` for the stage sums, four terms per block, ``dgemm`` for the dense
output's D product, with fused multiply-adds), so on a machine whose numpy uses that
OpenBLAS kernel (Haswell's, on the study machine) the trajectory is scipy's bit for bit;
elsewhere it differs by rounding.

Why: the optimiser re-simulates its candidate controls many times, where scipy spends
about 1.7 ms of Python per constant piece. On a random 150-piece control over 40 swings of
the benchmark problem (``python -m benchmarks.bench_dop853``, CPU time after a warm-up):
252 ms in scipy against 1.7 ms here (146x), with every sample and event time identical.
The reported result stays verified by scipy itself.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic
from scipy.integrate._ivp import dop853_coefficients as _coefficients

from models.checks import InputError, check_int_range
from models.dynamics import G
from models.fastsim import rhs_numba
from models.reference import Trajectory, _piecewise_inputs, _unique_events

__all__ = ["simulate_piecewise_constant_fast"]

_EPS = float(np.finfo(float).eps)
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_ERROR_EXPONENT = -1.0 / (7 + 1)  # error estimator of order 7
_N_STAGES = _coefficients.N_STAGES  # 12
_ROOT_TOL = 4 * _EPS  # solve_ivp's brentq xtol and rtol
_ROOT_ITERATIONS = 100  # brentq's default maxiter
_TOO_SMALL_STEP = "Required step size is less than spacing between numbers."
_ABOUT_EVENTS = 16  # initial event capacity per piece (grown when full)

# scipy's tableau, copied once so that the kernels see plain contiguous arrays
_A = np.ascontiguousarray(_coefficients.A, dtype=float)
_B = np.ascontiguousarray(_coefficients.B, dtype=float)
_C = np.ascontiguousarray(_coefficients.C, dtype=float)
_E3 = np.ascontiguousarray(_coefficients.E3, dtype=float)
_E5 = np.ascontiguousarray(_coefficients.E5, dtype=float)
_D = np.ascontiguousarray(_coefficients.D, dtype=float)


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's fma), as OpenBLAS's dgemm kernel accumulates."""
    signature = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, sig, args):
        double = ir.DoubleType()
        fma = builder.module.declare_intrinsic("llvm.fma", [double],
                                               ir.FunctionType(double, [double] * 3))
        return builder.call(fma, args)

    return signature, codegen


# --------------------------------------------------------------------------- sums
@njit(cache=True, fastmath=False)
def _stage_sum(K, weights, n, j):
    """``sum_i K[i, j] weights[i]`` over ``i < n`` in the order of OpenBLAS's dgemv for a
    3-row matrix (numpy's ``np.dot(K[:n].T, weights[:n])``): blocks of four as two pairs,
    then the rest one by one."""
    total = 0.0
    i = 0
    while i + 4 <= n:
        total += K[i, j] * weights[i] + K[i + 1, j] * weights[i + 1]
        total += K[i + 2, j] * weights[i + 2] + K[i + 3, j] * weights[i + 3]
        i += 4
    while i < n:
        total += K[i, j] * weights[i]
        i += 1
    return total


@njit(cache=True, fastmath=False)
def _rms(v0, v1, v2):
    """scipy's ``common.norm``: ``np.linalg.norm(v) / sqrt(3)`` for three components."""
    return math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) / 3.0 ** 0.5


@njit(cache=True, fastmath=False)
def _first_max(a, b):
    """Python's ``max(a, b)`` (``a`` unless ``b > a``: a NaN ``b`` gives ``a``)."""
    return b if b > a else a


@njit(cache=True, fastmath=False)
def _first_min(a, b):
    """Python's ``min(a, b)``."""
    return b if b < a else a


# --------------------------------------------------------------------------- stepping
@njit(cache=True, fastmath=False)
def _rhs_into(row, t, y, law, physics):
    """Write ``f(t, y)`` into ``row``; ``law = (t0, speed, accel)``, ``physics = (g,
    damping, drag)``: the cable speed is ``speed + accel (t - t0)`` (``speed`` itself,
    without time arithmetic, when ``accel = 0``, as the reference's right-hand side)."""
    t0, speed, accel = law
    u = speed if accel == 0.0 else speed + accel * (t - t0)
    row[0], row[1], row[2] = rhs_numba(y[0], y[1], y[2], u, physics[0], False,
                                       physics[1], physics[2])


@njit(cache=True, fastmath=False)
def _initial_step(t0, y0, f0, t_bound, rtol, atol, law, physics, work):
    """``common.select_initial_step`` (error estimator order 7, no maximum step), s."""
    interval_length = abs(t_bound - t0)
    if interval_length == 0.0:
        return 0.0
    scale = atol + np.abs(y0) * rtol
    d0 = _rms(y0[0] / scale[0], y0[1] / scale[1], y0[2] / scale[2])
    d1 = _rms(f0[0] / scale[0], f0[1] / scale[1], f0[2] / scale[2])
    h0 = 1e-6 if d0 < 1e-5 or d1 < 1e-5 else 0.01 * d0 / d1
    h0 = _first_min(h0, interval_length)
    y1 = y0 + h0 * 1.0 * f0
    _rhs_into(work, t0 + h0 * 1.0, y1, law, physics)
    d2 = _rms((work[0] - f0[0]) / scale[0], (work[1] - f0[1]) / scale[1],
              (work[2] - f0[2]) / scale[2]) / h0
    if d1 <= 1e-15 and d2 <= 1e-15:
        h1 = _first_max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / _first_max(d1, d2)) ** (1.0 / (7 + 1))
    return _first_min(_first_min(100 * h0, h1), interval_length)


@njit(cache=True, fastmath=False)
def _rk_stages(t, y, h, K, y_new, coefficients, law, physics):
    """``rk.rk_step``: stages 1..11 into ``K`` (``K[0]`` holds ``f(t, y)``), the 8th-order
    solution into ``y_new`` and ``f(t + h, y_new)`` into ``K[12]``."""
    A, B, C = coefficients[0], coefficients[1], coefficients[2]
    point = np.empty(3)
    for s in range(1, _N_STAGES):
        for j in range(3):
            point[j] = y[j] + _stage_sum(K, A[s], s, j) * h
        _rhs_into(K[s], t + C[s] * h, point, law, physics)
    for j in range(3):
        y_new[j] = y[j] + h * _stage_sum(K, B, _N_STAGES, j)
    _rhs_into(K[_N_STAGES], t + h, y_new, law, physics)


@njit(cache=True, fastmath=False)
def _error_norm(K, h, scale, coefficients):
    """DOP853's ``_estimate_error_norm``: the 5th-order estimate damped by the 3rd."""
    E3, E5 = coefficients[3], coefficients[4]
    n = _N_STAGES + 1
    e5 = [_stage_sum(K, E5, n, j) / scale[j] for j in range(3)]
    e3 = [_stage_sum(K, E3, n, j) / scale[j] for j in range(3)]
    e5_norm_2 = math.sqrt(e5[0] * e5[0] + e5[1] * e5[1] + e5[2] * e5[2]) ** 2
    e3_norm_2 = math.sqrt(e3[0] * e3[0] + e3[1] * e3[1] + e3[2] * e3[2]) ** 2
    if e5_norm_2 == 0.0 and e3_norm_2 == 0.0:
        return 0.0
    denom = e5_norm_2 + 0.01 * e3_norm_2
    return abs(h) * e5_norm_2 / math.sqrt(denom * 3)


@njit(cache=True, fastmath=False)
def _step(t, y, h_abs, t_bound, rtol, atol, K, y_new, coefficients, law, physics):
    """``RungeKutta._step_impl``: one accepted step from ``(t, y)`` (``K[0] = f(t, y)``).

    Returns ``(ok, t_new, h_abs_next)``; ``ok`` False when the step underflows.
    """
    min_step = 10 * abs(np.nextafter(t, np.inf) - t)
    if h_abs < min_step:
        h_abs = min_step
    rejected = False
    while True:
        if h_abs < min_step:
            return False, t, h_abs
        t_new = t + h_abs
        if t_new - t_bound > 0:
            t_new = t_bound
        h = t_new - t
        h_abs = abs(h)
        _rk_stages(t, y, h, K, y_new, coefficients, law, physics)
        scale = atol + np.maximum(np.abs(y), np.abs(y_new)) * rtol
        error_norm = _error_norm(K, h, scale, coefficients)
        if error_norm < 1:
            factor = _MAX_FACTOR if error_norm == 0 else _first_min(
                _MAX_FACTOR, _SAFETY * error_norm ** _ERROR_EXPONENT)
            if rejected:
                factor = _first_min(1.0, factor)
            return True, t_new, h_abs * factor
        h_abs *= _first_max(_MIN_FACTOR, _SAFETY * error_norm ** _ERROR_EXPONENT)
        rejected = True


# --------------------------------------------------------------------------- dense output
@njit(cache=True, fastmath=False)
def _dense_coefficients(t_old, h, y_old, y, K, F, coefficients, law, physics):
    """DOP853's ``_dense_output_impl``: stages 13..15 into ``K``, the interpolant's rows
    into ``F`` (``K[12]`` is ``f`` at the step's end)."""
    A, C, D = coefficients[0], coefficients[2], coefficients[5]
    point = np.empty(3)
    for s in range(_N_STAGES + 1, K.shape[0]):
        for j in range(3):
            point[j] = y_old[j] + _stage_sum(K, A[s], s, j) * h
        _rhs_into(K[s], t_old + C[s] * h, point, law, physics)
    for j in range(3):
        delta_y = y[j] - y_old[j]
        F[0, j] = delta_y
        F[1, j] = h * K[0, j] - delta_y
        F[2, j] = 2 * delta_y - h * (K[_N_STAGES, j] + K[0, j])
        for row in range(D.shape[0]):
            product = 0.0
            for s in range(K.shape[0]):
                product = _fma(D[row, s], K[s, j], product)
            F[3 + row, j] = h * product


@njit(cache=True, fastmath=False)
def _dense_value(F, y_old, t_old, h, t, j):
    """Component ``j`` of ``Dop853DenseOutput(t)``: the nested product in ``x`` and
    ``1 - x``, from the highest row down."""
    x = (t - t_old) / h
    value = 0.0
    for i in range(F.shape[0]):
        value += F[F.shape[0] - 1 - i, j]
        value *= x if i % 2 == 0 else 1 - x
    return value + y_old[j]


@njit(cache=True, fastmath=False)
def _brent_root(F, y_old, t_old, h, j, xa, xb):
    """scipy's ``brentq`` (its C loop, ``xtol = rtol = 4 EPS``, 100 iterations) on component
    ``j`` of the dense output between ``xa`` and ``xb``, s.

    Where the interpolant has one sign at both ends (brentq would refuse it; possible only
    when the step's end value is exactly 0 and the interpolant there a rounding away from
    it), the end nearer the root is returned.
    """
    xpre, xcur = xa, xb
    fpre = _dense_value(F, y_old, t_old, h, xpre, j)
    fcur = _dense_value(F, y_old, t_old, h, xcur, j)
    if fpre * fcur > 0:
        return xpre if abs(fpre) <= abs(fcur) else xcur
    if fpre == 0:
        return xpre
    if fcur == 0:
        return xcur
    xblk, fblk, spre, scur = 0.0, 0.0, 0.0, 0.0
    for _ in range(_ROOT_ITERATIONS):
        if fpre != 0 and fcur != 0 and (math.copysign(1.0, fpre) != math.copysign(1.0, fcur)):
            xblk, fblk = xpre, fpre
            spre = scur = xcur - xpre
        if abs(fblk) < abs(fcur):
            xpre, xcur, xblk = xcur, xblk, xcur
            fpre, fcur, fblk = fcur, fblk, fcur
        delta = (_ROOT_TOL + _ROOT_TOL * abs(xcur)) / 2
        sbis = (xblk - xcur) / 2
        if fcur == 0 or abs(sbis) < delta:
            return xcur
        spre, scur = _brent_increment(xpre, xcur, xblk, fpre, fcur, fblk, spre, scur,
                                      sbis, delta)
        xpre, fpre = xcur, fcur
        xcur += scur if abs(scur) > delta else (delta if sbis > 0 else -delta)
        fcur = _dense_value(F, y_old, t_old, h, xcur, j)
    return xcur


@njit(cache=True, fastmath=False)
def _brent_increment(xpre, xcur, xblk, fpre, fcur, fblk, spre, scur, sbis, delta):
    """Brent's next ``(spre, scur)``: inverse quadratic (or secant) step if it is short
    enough, else bisection."""
    if abs(spre) > delta and abs(fcur) < abs(fpre):
        if xpre == xblk:  # secant
            stry = -fcur * (xcur - xpre) / (fcur - fpre)
        else:  # inverse quadratic extrapolation
            dpre = (fpre - fcur) / (xpre - xcur)
            dblk = (fblk - fcur) / (xblk - xcur)
            stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre))
        limit = 3 * abs(sbis) - delta
        if 2 * abs(stry) < (abs(spre) if abs(spre) < limit else limit):  # C's MIN
            return scur, stry
    return sbis, sbis


# --------------------------------------------------------------------------- one piece
@njit(cache=True, fastmath=False)
def _piece_samples(t0, t1, m):
    """``np.unique(np.linspace(t0, t1, m + 1)[1:])`` (numpy's linspace arithmetic)."""
    step = (t1 - t0) / m
    grid = np.empty(m)
    for i in range(1, m + 1):
        grid[i - 1] = (i / m) * (t1 - t0) + t0 if step == 0 else i * step + t0
    grid[m - 1] = t1
    grid = np.sort(grid)
    keep = np.ones(m, dtype=np.bool_)
    for i in range(1, m):
        keep[i] = grid[i] != grid[i - 1]
    return grid[keep]


@njit(cache=True, fastmath=False)
def _crossed(before, after):
    """``find_active_events`` for an event without direction."""
    return (before <= 0 and after >= 0) or (before >= 0 and after <= 0)


@njit(cache=True, fastmath=False)
def _record_events(step, F, y_old, y_new, g_old, bottoms, turns):
    """Locate the events of one step (``step = (t_old, t_new, h)``) on its dense output,
    bottoms (theta = 0) first as solve_ivp orders them; append bottom times and turning
    ``[t, theta, omega, r]``."""
    t_old, t_new, h = step
    if _crossed(g_old[0], y_new[0]):
        bottoms.append(_brent_root(F, y_old, t_old, h, 0, t_old, t_new))
    if _crossed(g_old[1], y_new[1]):
        root = _brent_root(F, y_old, t_old, h, 1, t_old, t_new)
        turns.append(root)
        for j in range(3):
            turns.append(_dense_value(F, y_old, t_old, h, root, j))


@njit(cache=True, fastmath=False)
def _integrate_piece(t0, t1, x, samples, law, physics, tolerances, coefficients, out,
                     bottoms, turns):
    """``solve_ivp(method="DOP853", t_eval=samples, events=(theta, omega))`` on one piece
    from state ``x`` (overwritten with the last sample). Samples go to ``out = (t, y,
    count)`` from row ``count[0]`` on, events to the lists. Returns False if a step
    underflows."""
    rtol, atol = tolerances
    t_out, y_out, n_out = out[0], out[1], out[2]
    K = np.empty((_coefficients.N_STAGES_EXTENDED, 3))
    F = np.empty((_coefficients.INTERPOLATOR_POWER, 3))
    y, y_new = x.copy(), np.empty(3)
    _rhs_into(K[0], t0, y, law, physics)
    h_abs = _initial_step(t0, y, K[0].copy(), t1, rtol, atol, law, physics, np.empty(3))
    t, g_old, i_sample = t0, x[:2].copy(), 0
    while True:
        ok, t_new, h_abs = _step(t, y, h_abs, t1, rtol, atol, K, y_new, coefficients, law,
                                 physics)
        if not ok:
            return False
        h = t_new - t
        have_samples = i_sample < samples.size and samples[i_sample] <= t_new
        if have_samples or _crossed(g_old[0], y_new[0]) or _crossed(g_old[1], y_new[1]):
            _dense_coefficients(t, h, y, y_new, K, F, coefficients, law, physics)
            _record_events((t, t_new, h), F, y, y_new, g_old, bottoms, turns)
        while i_sample < samples.size and samples[i_sample] <= t_new:
            k = n_out[0]
            t_out[k] = samples[i_sample]
            for j in range(3):
                y_out[j, k] = _dense_value(F, y, t, h, samples[i_sample], j)
            n_out[0] += 1
            i_sample += 1
        g_old[0], g_old[1] = y_new[0], y_new[1]
        y[:] = y_new
        K[0] = K[_N_STAGES]
        t = t_new
        if t - t1 >= 0:
            x[:] = y_out[:, n_out[0] - 1]
            return True


# --------------------------------------------------------------------------- all pieces
@njit(cache=True, fastmath=False)
def _as_array(values):
    out = np.empty(len(values))
    for i in range(len(values)):
        out[i] = values[i]
    return out


@njit(cache=True, fastmath=False)
def _integrate_pieces(t_grid, u, accel, x0, m, physics, tolerances, coefficients):
    """The reference's loop over pieces, restarting DOP853 at every switch.

    Returns ``(t, y, u, t_bottom, turns, failed)``: samples, event times, turning rows
    ``[t, theta, omega, r]`` and the index of the piece whose step underflowed (-1: none).
    """
    n = u.size
    t_out, y_out, u_out = np.empty(1 + n * m), np.empty((3, 1 + n * m)), np.empty(1 + n * m)
    n_out = np.zeros(1, dtype=np.int64)
    t_out[0], y_out[:, 0], n_out[0] = t_grid[0], x0, 1
    u_out[0] = u[0] if n > 0 else 0.0
    x = x0.copy()
    bottoms, turns = [0.0 for _ in range(0)], [0.0 for _ in range(0)]
    for k in range(n):
        t0, t1 = t_grid[k], t_grid[k + 1]
        if not t1 > t0:  # an arc of zero duration
            continue
        first, n_bottoms, n_turns = n_out[0], len(bottoms), len(turns)
        if not _integrate_piece(t0, t1, x, _piece_samples(t0, t1, m),
                                (t0, u[k], accel[k]), physics, tolerances, coefficients,
                                (t_out, y_out, n_out), bottoms, turns):
            n_out[0] = first  # the reference keeps nothing of a failed piece
            while len(bottoms) > n_bottoms:
                bottoms.pop()
            while len(turns) > n_turns:
                turns.pop()
            return _results(t_out, y_out, u_out, n_out[0], bottoms, turns, k)
        for i in range(first, n_out[0]):
            u_out[i] = u[k] + accel[k] * (t_out[i] - t0)
        if accel[k] == 0.0:  # the speed jumps at t1: the end sample holds the next one
            u_out[n_out[0] - 1] = u[min(k + 1, n - 1)]
    return _results(t_out, y_out, u_out, n_out[0], bottoms, turns, -1)


@njit(cache=True, fastmath=False)
def _results(t_out, y_out, u_out, count, bottoms, turns, failed):
    return (t_out[:count], y_out[:, :count], u_out[:count], _as_array(bottoms),
            _as_array(turns).reshape(-1, 4), failed)


# --------------------------------------------------------------------------- public
def _check_tolerances(rtol: float, atol) -> tuple[float, np.ndarray]:
    """scipy's ``validate_tol`` at the door: rtol raised to 100 EPS (with scipy's
    warning), atol a scalar or one value per state, >= 0."""
    rtol = float(rtol)
    if rtol < 100 * _EPS:
        warnings.warn(f"At least one element of `rtol` is too small. Setting "
                      f"`rtol = np.maximum(rtol, {100 * _EPS})`.", stacklevel=3)
        rtol = 100 * _EPS
    atol = np.asarray(atol, dtype=float)
    if atol.ndim > 0 and atol.shape != (3,):
        raise InputError(f"atol must be a number or one per state, got shape {atol.shape}")
    if np.any(atol < 0):
        raise InputError("atol must be >= 0")
    return rtol, np.ascontiguousarray(np.broadcast_to(atol, (3,)), dtype=float)


def simulate_piecewise_constant_fast(
    t_grid: np.ndarray, u: np.ndarray, x0, *, g: float = G, rtol: float = 1e-11,
    atol: float | np.ndarray | None = None, samples_per_interval: int = 1,
    acceleration: np.ndarray | None = None, damping: float = 0.0, drag: float = 0.0,
) -> Trajectory:
    """:func:`models.reference.simulate_piecewise_constant`, compiled: the same arguments,
    checks and :class:`~models.reference.Trajectory`, from scipy's DOP853 steps.

    Parameters
    ----------
    t_grid : ndarray, shape (N + 1,)
        Mesh times, s; ``u[k]`` holds on ``[t_grid[k], t_grid[k + 1])`` (a piece of zero
        length is skipped).
    u : ndarray, shape (N,)
        Cable speed on each interval, m/s (with ``acceleration``: at its start).
    x0 : array_like, shape (3,)
        Initial ``[theta (rad), omega (rad/s), r (m)]``.
    g : float
        Gravity, m/s^2.
    rtol, atol : float
        DOP853's tolerances (``atol`` also one per state); the default ``atol`` is the
        reference's, 1e-12 scaled by the initial swing.
    samples_per_interval : int
        Output points per interval, >= 1.
    acceleration : ndarray, shape (N,), optional
        Cable acceleration on each interval, m/s^2 (default: zero).
    damping, drag : float
        Linear damping b (1/s) and quadratic drag k (1/m), >= 0.

    Returns
    -------
    Trajectory
        As the reference's: samples at the refined mesh, ``u`` just after each sample,
        bottom crossings, turning points and their states; ``success`` False (and the
        samples up to the failed piece) when a step underflows.
    """
    t_grid, u, accel, x, atol, damping, drag = _piecewise_inputs(
        t_grid, u, x0, g, atol, acceleration, damping, drag)
    m = check_int_range("samples_per_interval", samples_per_interval, 1)
    rtol, atol = _check_tolerances(rtol, atol)
    t, y, speeds, t_bottom, turns, failed = _integrate_pieces(
        t_grid, u, accel, x, m, (float(g), damping, drag), (rtol, atol),
        (_A, _B, _C, _E3, _E5, _D))
    t_turn, x_turn = _unique_events([turns[:, 0]], [turns[:, 1:]])
    message = "integration successful" if failed < 0 else f"interval {failed}: {_TOO_SMALL_STEP}"
    return Trajectory(
        t=t, theta=y[0], omega=y[1], r=y[2], u=speeds if u.size else u[:0],
        t_bottom=_unique_events([t_bottom]), t_turn=t_turn, success=failed < 0,
        message=message, x_turn=x_turn,
    )
