"""The optimal-forcing problem (docs/MODEL.md §3), its transcription settings, and their dict form.

Three frozen dataclasses describe the *problem* (:class:`Pendulum`, :class:`Limits`,
:class:`Horizon`, gathered in :class:`Problem`); :class:`Collocation` is the *method*.
Every value is checked when the object is made, so a bad configuration is refused with a
message naming the key and the value before any NLP is built.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from models.checks import (
    InputError,
    check_angle,
    check_choice,
    check_finite,
    check_int_range,
    check_nonnegative,
    check_positive,
    check_real,
    reject_unknown,
)
from models.dynamics import G, angular_energy, tension

__all__ = [
    "Pendulum",
    "Limits",
    "Horizon",
    "Objective",
    "OBJECTIVE_KINDS",
    "Problem",
    "Collocation",
    "config_from_dict",
    "config_to_dict",
    "check_resolution",
    "check_initial_swing",
    "MIN_INTERVALS",
    "MIN_DURATION",
    "check_instance",
    "MAX_NLP_VARIABLES",
    "MIN_INTERVALS_PER_SWING",
    "SECTIONS",
]

SCHEMES = ("radau", "legendre")

OBJECTIVE_KINDS = ("max_energy", "min_energy", "min_time", "min_stroke")
"""What the optimal forcing optimises (docs/MODEL.md §3.6): the most or the least
E(T)/E(0) at the horizon, the least time to reach a target E(T)/E(0), the least cable
travel that ends at or above a target E(T)/E(0)."""

TARGETED_KINDS = ("min_time", "min_stroke")
"""The kinds that need ``objective.target``."""

MIN_INTERVALS = 8
"""Fewest mesh intervals: the re-simulated r(t) at 4 samples per interval must give the
spectrum of the modulation (:mod:`models.spectrum`) its 8 samples."""

MAX_NLP_VARIABLES = 250_000
"""Largest NLP accepted (about 17 800 intervals at degree 3): beyond it IPOPT needs
gigabytes of memory and hours. The largest benchmarked mesh, 1600 intervals, has 22 400."""

MIN_DURATION = 1e-6
"""Shortest horizon accepted, s: over a microsecond a cable speed of 1 m/s changes the
energy of a 1-m pendulum by about a part in a million, and ``T / intervals`` of a
subnormal duration divides by zero."""

MIN_INTERVALS_PER_SWING = 2
"""A mesh needs at least this many intervals per small-angle swing period 2 pi sqrt(r(0)/g)
of the horizon; a coarser one cannot hold a pull-in and a let-out in each swing (and the
re-simulation of a horizon of very many swings would take hours)."""


PENDULUM_KEYS = {"theta": "pendulum.theta", "omega": "pendulum.omega",
                 "length": "pendulum.length", "g": "pendulum.g"}


def check_initial_swing(theta: float, omega: float, length: float, g: float,
                        names: dict[str, str] | None = None) -> float:
    """The initial angular energy E(0), J/kg, checked physically: finite (no overflow of
    r^2 omega^2 or g r) and positive (a swing whose gain E(T)/E(0) is defined).

    Parameters
    ----------
    theta, omega, length, g : float
        rad, rad/s, m, m/s^2 (each already checked on its own).
    names : dict, optional
        How the message names each value (default: the TOML keys, ``pendulum.theta``...).
    """
    names = names or PENDULUM_KEYS
    values = (f"{names['theta']} = {theta!r} rad, {names['omega']} = {omega!r} rad/s, "
              f"{names['length']} = {length!r} m, {names['g']} = {g!r} m/s^2")
    try:
        energy, scale = float(angular_energy(theta, omega, length, g)), 2.0 * g * length
    except OverflowError:
        energy = scale = math.inf
    if not (math.isfinite(energy) and math.isfinite(scale)):
        raise InputError(f"{values}: the initial angular energy E(0) = r^2 omega^2/2 + g r "
                         f"(1 - cos theta) overflows; give physical magnitudes")
    if theta == 0 and omega == 0:
        raise InputError(f"{names['theta']} and {names['omega']} are both 0: the initial swing "
                         f"has no angular energy, so the gain E(T)/E(0) is undefined")
    if not energy > 0:
        raise InputError(f"{values}: the initial angular energy E(0) is 0 to double precision, "
                         f"too small for the gain E(T)/E(0) to be defined")
    return energy


@dataclass(frozen=True)
class Pendulum:
    """Pendulum and initial state.

    Attributes
    ----------
    g : float
        Gravity, m/s^2.
    length : float
        Initial cable length r(0), m.
    theta : float
        Initial angle θ(0), rad, in (-π, π].
    omega : float
        Initial angular velocity θ'(0), rad/s.
    damping : float
        Linear damping b of the swing, 1/s (``-b θ'`` in θ'', e.g. pivot friction); 0: none.
    drag : float
        Quadratic air drag k on the bob, 1/m (``-k r θ' |θ'|`` in θ''); 0: none.
    """

    g: float = G
    length: float = 10.0
    theta: float = 0.2
    omega: float = 0.0
    damping: float = 0.0
    drag: float = 0.0

    def __post_init__(self) -> None:
        _store(self, "g", check_positive("pendulum.g", self.g))
        _store(self, "length", check_positive("pendulum.length", self.length))
        _store(self, "theta", check_angle("pendulum.theta", self.theta))
        _store(self, "omega", check_finite("pendulum.omega", self.omega))
        _store(self, "damping", check_nonnegative("pendulum.damping", self.damping))
        _store(self, "drag", check_nonnegative("pendulum.drag", self.drag))
        check_initial_swing(self.theta, self.omega, self.length, self.g)

    @property
    def initial_state(self) -> tuple[float, float, float]:
        """``(theta, omega, r)`` at t = 0 (rad, rad/s, m)."""
        return (self.theta, self.omega, self.length)

    @property
    def lossless(self) -> bool:
        """True on the paper's ideal model (no damping, no drag)."""
        return self.damping == 0 and self.drag == 0

    @property
    def initial_energy(self) -> float:
        """Angular energy at t = 0, J/kg."""
        return float(angular_energy(self.theta, self.omega, self.length, self.g))


def _finite(name: str, meaning: str) -> property:
    """A read-only flag of :class:`Limits`: True when the limit ``name`` is finite, which
    is when the constraint it bounds is in the programme."""
    return property(lambda self: math.isfinite(getattr(self, name)),
                    doc=f"True when {meaning} (``{name}`` finite).")


@dataclass(frozen=True)
class Limits:
    """Bounds on the cable.

    Attributes
    ----------
    pull_speed, let_speed : float
        ``-pull_speed <= u <= let_speed``, m/s.
    min_descent_rate, max_descent_rate : float
        ``min <= (r(T) - r(0)) / T <= max``, m/s (max may be inf).
    min_length, max_length : float
        ``min_length <= r(t) <= max_length``, m (max may be inf).
    stroke : float
        Cable travel budget ``∫|u| dt <= stroke``, m (inf: no budget).
    min_tension : float
        Cable tension per unit mass ``g cos θ + r ω² >= min_tension`` on every arc, m/s²
        (0: a cable that must stay taut; -inf: a rigid rod). With ``max_acceleration``
        inf the impulses of r'' where u jumps are left out, as in the paper's
        idealisation; with it finite the tension is exact, ``g cos θ + r ω² - r''``.
    max_angle : float
        ``|θ(t)| <= max_angle``, rad (π: the mass never goes round; inf: it may).
    max_acceleration : float
        The winch's greatest acceleration ``|r''| <= max_acceleration``, m/s² (> 0; inf:
        the cable speed may jump, the paper's model). Finite, the cable speed is a state
        that starts at rest and the control is r'' (:mod:`ocp.winch`).
    """

    pull_speed: float = 0.4
    let_speed: float = 0.8
    min_descent_rate: float = 0.0
    max_descent_rate: float = math.inf
    min_length: float = 1.0
    max_length: float = 100.0
    stroke: float = math.inf
    min_tension: float = 0.0
    max_angle: float = math.pi
    max_acceleration: float = math.inf

    def __post_init__(self) -> None:
        checked = {
            "pull_speed": check_nonnegative("limits.pull_speed", self.pull_speed),
            "let_speed": check_nonnegative("limits.let_speed", self.let_speed),
            "min_descent_rate": check_finite("limits.min_descent_rate", self.min_descent_rate),
            "max_descent_rate": _check_real_or_inf("limits.max_descent_rate",
                                                   self.max_descent_rate),
            "min_length": check_positive("limits.min_length", self.min_length),
            "max_length": check_positive("limits.max_length", self.max_length, allow_inf=True),
            "stroke": check_nonnegative("limits.stroke", self.stroke, allow_inf=True),
            "min_tension": _check_real_or_minus_inf("limits.min_tension", self.min_tension),
            "max_angle": check_positive("limits.max_angle", self.max_angle, allow_inf=True),
            "max_acceleration": check_positive("limits.max_acceleration",
                                               self.max_acceleration, allow_inf=True),
        }
        for name, value in checked.items():
            _store(self, name, value)
        pairs = [
            ("limits.min_descent_rate", self.min_descent_rate, "limits.max_descent_rate",
             self.max_descent_rate),
            ("limits.min_length", self.min_length, "limits.max_length", self.max_length),
            ("limits.min_descent_rate", self.min_descent_rate, "limits.let_speed",
             self.let_speed),
            ("-limits.pull_speed", -self.pull_speed, "limits.max_descent_rate",
             self.max_descent_rate),
        ]
        for low_name, low, high_name, high in pairs:
            if low > high:
                raise InputError(f"infeasible limits: {low_name} = {low!r} exceeds "
                                 f"{high_name} = {high!r}")
        fixed = [f"limits.pull_speed = limits.let_speed = {self.let_speed!r}"
                 if self.pull_speed == self.let_speed == 0 else None,
                 f"limits.min_length = limits.max_length = {self.max_length!r}"
                 if self.min_length == self.max_length else None,
                 "limits.stroke = 0.0 (no cable travel allowed)" if self.stroke == 0 else None]
        for reason in filter(None, fixed):
            raise InputError(f"{reason}: the cable cannot move, so E(T)/E(0) = 1 for every "
                             f"forcing and there is nothing to optimise")

    has_stroke_budget = _finite("stroke", "the cable travel is budgeted")
    finite_winch = _finite("max_acceleration", "the winch's acceleration is bounded")
    taut = _finite("min_tension", "the cable tension is bounded below")
    bounds_angle = _finite("max_angle", "``|θ|`` is bounded")


@dataclass(frozen=True)
class Horizon:
    """Time horizon.

    Attributes
    ----------
    duration : float
        Horizon T, s.
    """

    duration: float = 60.0

    def __post_init__(self) -> None:
        _store(self, "duration", check_positive("horizon.duration", self.duration))
        if self.duration < MIN_DURATION:
            raise InputError(f"horizon.duration = {self.duration!r} s is shorter than "
                             f"{MIN_DURATION:g} s: over such a horizon no cable speed changes "
                             f"E(T)/E(0) measurably, and its mesh steps underflow")


@dataclass(frozen=True)
class Objective:
    """What the forcing optimises.

    Attributes
    ----------
    kind : str
        ``"max_energy"`` (the most E(T)/E(0) at the horizon), ``"min_energy"`` (the least:
        damp the swing), ``"min_time"`` (the least T at which E(T)/E(0) reaches
        ``target``; ``horizon.duration`` is then the longest T allowed) or
        ``"min_stroke"`` (the least cable travel ``∫|u| dt`` with E(T)/E(0) >= ``target``).
    target : float or None
        The gain E(T)/E(0) to reach (dimensionless, > 0; above 1 pumps, below 1 damps);
        needed by ``min_time`` and ``min_stroke``, refused by the others.
    """

    kind: str = "max_energy"
    target: float | None = None

    def __post_init__(self) -> None:
        check_choice("objective.kind", self.kind, OBJECTIVE_KINDS)
        if self.target is None:
            if self.kind in TARGETED_KINDS:
                raise InputError(f"objective.kind = {self.kind!r} needs objective.target, the "
                                 f"gain E(T)/E(0) to reach (e.g. objective.target = 10.0)")
            return
        if isinstance(self.target, bool) or not isinstance(self.target, (int, float)):
            raise InputError(f"objective.target must be a number, got {self.target!r}")
        if self.kind not in TARGETED_KINDS:
            raise InputError(f"objective.target = {self.target!r} is not used by "
                             f"objective.kind = {self.kind!r} (only by "
                             f"{' and '.join(TARGETED_KINDS)}); leave it out")
        check_positive("objective.target", self.target)

    @property
    def maximises(self) -> bool:
        """True when a larger objective value is better (``max_energy`` alone)."""
        return self.kind == "max_energy"

    def better(self, value: float, other: float) -> bool:
        """Whether ``value`` is strictly better than ``other`` for this objective."""
        return value > other if self.maximises else value < other

    def merit(self, value: float) -> float:
        """``value`` signed so that larger is better (for ranking)."""
        return value if self.maximises else -value

    def summary(self) -> dict:
        """``{"kind", "target"}``, as written to summary.json."""
        return {"kind": self.kind, "target": self.target}


@dataclass(frozen=True)
class Problem:
    """Optimise the swing's energy (by default: maximise E(T)/E(0)) for a pendulum, under
    limits, over a horizon (docs/MODEL.md §3; other objectives: :class:`Objective`)."""

    pendulum: Pendulum = field(default_factory=Pendulum)
    limits: Limits = field(default_factory=Limits)
    horizon: Horizon = field(default_factory=Horizon)
    objective: Objective = field(default_factory=Objective)

    def __post_init__(self) -> None:
        for name, cls in (("pendulum", Pendulum), ("limits", Limits), ("horizon", Horizon)):
            check_instance(f"problem.{name}", getattr(self, name), cls)
        p, lim, T = self.pendulum, self.limits, self.horizon.duration
        if not abs(p.theta) <= lim.max_angle:
            raise InputError(f"infeasible limits: the initial state has |pendulum.theta| = "
                             f"{abs(p.theta)!r} rad, beyond limits.max_angle = "
                             f"{lim.max_angle!r} rad")
        tension0 = float(tension(p.theta, p.omega, p.length, g=p.g))
        if not tension0 >= lim.min_tension:
            raise InputError(f"infeasible limits: the initial state's cable tension g cos(theta)"
                             f" + r omega^2 = {tension0:.6g} m/s^2 is below limits.min_tension "
                             f"= {lim.min_tension!r} m/s^2 (pendulum.theta = {p.theta!r}, "
                             f"pendulum.omega = {p.omega!r})")
        if not lim.min_length <= p.length <= lim.max_length:
            raise InputError(f"infeasible limits: pendulum.length = {p.length!r} lies outside "
                             f"[limits.min_length, limits.max_length] = "
                             f"[{lim.min_length!r}, {lim.max_length!r}]")
        low, high = self.final_length_bounds
        if low > high:
            raise InputError(f"infeasible limits: the descent bounds need r(T) in "
                             f"[{p.length + lim.min_descent_rate * T:g}, "
                             f"{p.length + lim.max_descent_rate * T:g}] m, outside the length "
                             f"bounds [{lim.min_length:g}, {lim.max_length:g}] m")
        if self.objective.kind == "min_stroke" and lim.has_stroke_budget:
            raise InputError(f"limits.stroke = {lim.stroke!r} m with objective.kind = "
                             f"'min_stroke': the cable travel is the objective there, not a "
                             f"budget; leave limits.stroke out")
        if lim.finite_winch:  # what ocp.winch's stage solves: max_energy
            if self.objective.kind != "max_energy":
                raise InputError(f"objective.kind = {self.objective.kind!r} with "
                                 f"limits.max_acceleration = {lim.max_acceleration!r} m/s^2: "
                                 f"a finite winch acceleration supports only 'max_energy'")
        forced = max(lim.min_descent_rate * T, -lim.max_descent_rate * T, 0.0)
        if lim.stroke < forced:
            raise InputError(f"infeasible limits: limits.stroke = {lim.stroke!r} m is less than "
                             f"the {forced:g} m of cable travel that the descent bounds force")

    @property
    def final_length_bounds(self) -> tuple[float, float]:
        """Bounds on r(T), m, from the descent rates and the length bounds together."""
        p, lim, T = self.pendulum, self.limits, self.horizon.duration
        low = max(p.length + lim.min_descent_rate * T, lim.min_length)
        high = min(p.length + lim.max_descent_rate * T, lim.max_length)
        return low, high


@dataclass(frozen=True)
class Collocation:
    """Direct collocation: u piecewise constant on ``intervals`` equal intervals, the state a
    polynomial of degree ``degree`` on each, collocated at Radau or Legendre points."""

    scheme: str = "radau"
    degree: int = 3
    intervals: int = 400

    def __post_init__(self) -> None:
        if not isinstance(self.scheme, str):
            raise InputError(f"method.scheme must be one of {', '.join(map(repr, SCHEMES))}, "
                             f"got {self.scheme!r}")
        check_choice("method.scheme", self.scheme, SCHEMES)
        _store(self, "degree", check_int_range("method.degree", self.degree, 1, 9))
        _store(self, "intervals", check_int_range("method.intervals", self.intervals,
                                                  MIN_INTERVALS))
        if self.nlp_variables > MAX_NLP_VARIABLES:
            raise InputError(f"method.intervals = {self.intervals} at method.degree = "
                             f"{self.degree} makes an NLP of up to {self.nlp_variables:,} "
                             f"variables, more than the {MAX_NLP_VARIABLES:,} this tool solves "
                             f"(at most {MAX_NLP_VARIABLES // self.variables_per_interval:,} "
                             f"intervals at this degree)")

    @property
    def variables_per_interval(self) -> int:
        """Most NLP variables per interval (:func:`ocp.layout.largest_layout`: the states
        at each collocation point and at the interval's end, and a stroke budget's u+, u-)."""
        from ocp.layout import largest_layout  # ocp.layout reads nothing of this module

        return largest_layout(1, self.degree).block

    @property
    def nlp_variables(self) -> int:
        """Upper bound on the NLP's number of variables (the initial state included)."""
        from ocp.layout import largest_layout

        return largest_layout(self.intervals, self.degree).size

    def refined(self) -> Collocation:
        """The same method on twice as many intervals."""
        return replace(self, intervals=2 * self.intervals)


SECTIONS = {"pendulum": Pendulum, "limits": Limits, "horizon": Horizon,
            "objective": Objective, "method": Collocation}


def _store(obj: Any, name: str, value: Any) -> None:
    """Set a checked field of a frozen dataclass to its canonical type (np.float32(0.2) is
    stored as the float 0.2, np.int64(400) as the int 400), so that equal inputs make equal
    objects whatever their numeric type."""
    object.__setattr__(obj, name, value)


def check_instance(name: str, value: Any, cls: type) -> Any:
    """Return ``value`` if it is a ``cls``; raise naming the field otherwise."""
    if not isinstance(value, cls):
        raise InputError(f"{name} must be a {cls.__name__}, got {type(value).__name__} "
                         f"{value!r:.80}")
    return value


def _check_real_or_inf(name: str, value: Any) -> float:
    number = check_real(name, value)
    if math.isnan(number):
        raise InputError(f"{name} must be a number, got {value!r}")
    if number == -math.inf:
        raise InputError(f"{name} must not be -inf")
    return number


def _check_real_or_minus_inf(name: str, value: Any) -> float:
    number = check_real(name, value)
    if math.isnan(number):
        raise InputError(f"{name} must be a number, got {value!r}")
    if number == math.inf:
        raise InputError(f"{name} must not be +inf")
    return number


def _section(name: str, values: Any):
    cls = SECTIONS[name]
    if not isinstance(values, dict):
        raise InputError(f"[{name}] must be a table of keys, got {values!r}")
    reject_unknown(f"[{name}]", values, [f.name for f in fields(cls)])
    return cls(**values)  # each constructor checks its own types and values


def config_from_dict(config: dict) -> tuple[Problem, Collocation]:
    """Build ``(Problem, Collocation)`` from a nested dict with the TOML's sections.

    Missing keys take the defaults; unknown sections or keys are an :class:`InputError`.
    """
    if not isinstance(config, dict):
        raise InputError(f"configuration must be a table, got {config!r}")
    reject_unknown("the configuration", config, SECTIONS)
    parts = {name: _section(name, config.get(name, {})) for name in SECTIONS}
    problem = Problem(parts["pendulum"], parts["limits"], parts["horizon"], parts["objective"])
    check_resolution(problem, parts["method"])
    return problem, parts["method"]


def check_resolution(problem: Problem, method: Collocation) -> None:
    """Refuse a mesh too coarse for the horizon (:data:`MIN_INTERVALS_PER_SWING`)."""
    p, T = problem.pendulum, problem.horizon.duration
    swings = T / (2 * math.pi * math.sqrt(p.length / p.g))
    least = math.ceil(MIN_INTERVALS_PER_SWING * swings)
    if method.intervals < least:
        raise InputError(f"method.intervals = {method.intervals} is too coarse for horizon."
                         f"duration = {T!r} s: the horizon holds {swings:.4g} small-angle swing "
                         f"periods at pendulum.length = {p.length!r} m, and the mesh needs at "
                         f"least {MIN_INTERVALS_PER_SWING} intervals per period "
                         f"(method.intervals >= {least:,})")


def config_to_dict(problem: Problem, method: Collocation) -> dict:
    """The nested-dict form of a configuration (inverse of :func:`config_from_dict`)."""
    return {
        "pendulum": asdict(problem.pendulum),
        "limits": asdict(problem.limits),
        "horizon": asdict(problem.horizon),
        "objective": {key: value for key, value in asdict(problem.objective).items()
                      if value is not None},
        "method": asdict(method),
    }
