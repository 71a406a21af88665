"""The optimal-forcing problem (docs/MODEL.md §3), its transcription settings, and their TOML form.

Three frozen dataclasses describe the *problem* (:class:`Pendulum`, :class:`Limits`,
:class:`Horizon`, gathered in :class:`Problem`); :class:`Collocation` is the *method*.
Every value is checked when the object is made, so a bad configuration is refused with a
message naming the key and the value before any NLP is built.
"""

from __future__ import annotations

import math
import sys
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from models.checks import (
    InputError,
    check_angle,
    check_choice,
    check_finite,
    check_int_range,
    check_nonnegative,
    check_positive,
    reject_unknown,
)
from models.dynamics import G, angular_energy, tension

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = [
    "Pendulum",
    "Limits",
    "Horizon",
    "Problem",
    "Collocation",
    "load_config",
    "config_from_dict",
    "config_to_dict",
    "with_override",
    "EXAMPLE_CONFIG",
]

EXAMPLE_CONFIG = Path(__file__).parent / "examples" / "default.toml"
"""The example problem shipped with the package (the defaults, spelled out)."""

SCHEMES = ("radau", "legendre")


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
    """

    g: float = G
    length: float = 10.0
    theta: float = 0.2
    omega: float = 0.0

    def __post_init__(self) -> None:
        check_positive("pendulum.g", self.g)
        check_positive("pendulum.length", self.length)
        check_angle("pendulum.theta", self.theta)
        check_finite("pendulum.omega", self.omega)
        if not self.initial_energy > 0:
            raise InputError("pendulum.theta and pendulum.omega are both 0: the initial swing has "
                             "no angular energy, so the gain E(T)/E(0) is undefined")

    @property
    def initial_state(self) -> tuple[float, float, float]:
        """``(theta, omega, r)`` at t = 0 (rad, rad/s, m)."""
        return (self.theta, self.omega, self.length)

    @property
    def initial_energy(self) -> float:
        """Angular energy at t = 0, J/kg."""
        return float(angular_energy(self.theta, self.omega, self.length, self.g))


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
        (0: a cable that must stay taut; -inf: a rigid rod). The impulses of r'' where u
        jumps are left out, as in the paper's idealisation.
    max_angle : float
        ``|θ(t)| <= max_angle``, rad (π: the mass never goes round; inf: it may).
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

    def __post_init__(self) -> None:
        check_nonnegative("limits.pull_speed", self.pull_speed)
        check_nonnegative("limits.let_speed", self.let_speed)
        check_finite("limits.min_descent_rate", self.min_descent_rate)
        _check_real_or_inf("limits.max_descent_rate", self.max_descent_rate)
        check_positive("limits.min_length", self.min_length)
        check_positive("limits.max_length", self.max_length, allow_inf=True)
        check_nonnegative("limits.stroke", self.stroke, allow_inf=True)
        _check_real_or_minus_inf("limits.min_tension", self.min_tension)
        check_positive("limits.max_angle", self.max_angle, allow_inf=True)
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

    @property
    def has_stroke_budget(self) -> bool:
        """True when ``stroke`` is finite."""
        return math.isfinite(self.stroke)

    @property
    def taut(self) -> bool:
        """True when the cable tension is bounded below (``min_tension`` finite)."""
        return math.isfinite(self.min_tension)

    @property
    def bounds_angle(self) -> bool:
        """True when ``|θ|`` is bounded (``max_angle`` finite)."""
        return math.isfinite(self.max_angle)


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
        check_positive("horizon.duration", self.duration)


@dataclass(frozen=True)
class Problem:
    """Maximise E(T)/E(0) for a pendulum, under limits, over a horizon (docs/MODEL.md §3)."""

    pendulum: Pendulum = field(default_factory=Pendulum)
    limits: Limits = field(default_factory=Limits)
    horizon: Horizon = field(default_factory=Horizon)

    def __post_init__(self) -> None:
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
        check_choice("method.scheme", self.scheme, SCHEMES)
        check_int_range("method.degree", self.degree, 1, 9)
        check_int_range("method.intervals", self.intervals, 2)

    def refined(self) -> Collocation:
        """The same method on twice as many intervals."""
        return replace(self, intervals=2 * self.intervals)


_SECTIONS = {"pendulum": Pendulum, "limits": Limits, "horizon": Horizon, "method": Collocation}


def _check_real_or_inf(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise InputError(f"{name} must be a number, got {value!r}")
    if value == -math.inf:
        raise InputError(f"{name} must not be -inf")


def _check_real_or_minus_inf(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value):
        raise InputError(f"{name} must be a number, got {value!r}")
    if value == math.inf:
        raise InputError(f"{name} must not be +inf")


def _section(name: str, values: Any):
    cls = _SECTIONS[name]
    if not isinstance(values, dict):
        raise InputError(f"[{name}] must be a table of keys, got {values!r}")
    reject_unknown(f"[{name}]", values, [f.name for f in fields(cls)])
    for f in fields(cls):
        if f.name not in values:
            continue
        value = values[f.name]
        wanted = (str,) if f.type == "str" else (int,) if f.type == "int" else (int, float)
        if isinstance(value, bool) or not isinstance(value, wanted):
            raise InputError(f"{name}.{f.name} must be {f.type}, got {value!r}")
    return cls(**values)


def config_from_dict(config: dict) -> tuple[Problem, Collocation]:
    """Build ``(Problem, Collocation)`` from a nested dict with the TOML's sections.

    Missing keys take the defaults; unknown sections or keys are an :class:`InputError`.
    """
    if not isinstance(config, dict):
        raise InputError(f"configuration must be a table, got {config!r}")
    reject_unknown("the configuration", config, _SECTIONS)
    parts = {name: _section(name, config.get(name, {})) for name in _SECTIONS}
    problem = Problem(parts["pendulum"], parts["limits"], parts["horizon"])
    return problem, parts["method"]


def load_config(path: str | Path) -> tuple[Problem, Collocation]:
    """Read a TOML configuration (see ``ocp/examples/default.toml``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"--config: no such file {str(path)!r}")
    try:
        with path.open("rb") as handle:
            raw = tomllib.load(handle)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    return config_from_dict(raw)


def config_to_dict(problem: Problem, method: Collocation) -> dict:
    """The nested-dict form of a configuration (inverse of :func:`config_from_dict`)."""
    return {
        "pendulum": asdict(problem.pendulum),
        "limits": asdict(problem.limits),
        "horizon": asdict(problem.horizon),
        "method": asdict(method),
    }


def with_override(config: dict, key: str, value: Any) -> dict:
    """A copy of a nested config dict with ``section.name = value`` set (e.g. for sweeps)."""
    section, _, name = key.partition(".")
    if section not in _SECTIONS or not name:
        raise InputError(f"unknown key {key!r}: expected SECTION.NAME with SECTION one of "
                         f"{', '.join(_SECTIONS)}")
    reject_unknown(f"[{section}]", [name], [f.name for f in fields(_SECTIONS[section])])
    updated = {s: dict(v) for s, v in config.items()}
    updated.setdefault(section, {})[name] = value
    return updated
