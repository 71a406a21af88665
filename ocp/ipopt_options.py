"""IPOPT's own option list, read from IPOPT, to check ``--ipopt OPTION=VALUE`` at the door.

IPOPT documents every option it knows (name, type, range or allowed values) when asked
with ``print_options_documentation``. :func:`ipopt_options` asks once per process (a tiny
NLP built and "solved" with zero iterations in a child process, IPOPT's printed output
captured) and parses the listing; :func:`check_ipopt_options` then checks each option's
name, type and value against it, so that a bad option is one line naming it, before any NLP
of the problem is built, rather than a CasADi error from inside the solve.
"""

from __future__ import annotations

import difflib
import functools
import math
import re
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass

from models.checks import InputError, check_int_range, check_real

__all__ = ["IpoptOption", "ipopt_options", "check_ipopt_options", "linear_solver_loads",
           "MAX_PRINT_LEVEL", "CASADI_OPTIONS", "REFUSED_OPTIONS", "INT_RANGE"]

MAX_PRINT_LEVEL = 5
"""Highest ``print_level`` accepted: IPOPT's iteration table. Above it IPOPT prints vectors
and matrices at every iteration, gigabytes for one solve of the default problem."""

CASADI_OPTIONS = {"print_time": bool}
"""Options of CasADi's nlpsol (not IPOPT's) that ``--ipopt`` passes through."""

REFUSED_OPTIONS = {
    "option_file_name": "IPOPT would read its options from that file, past these checks "
                        "(and a file that is not an options file stops IPOPT at start-up)",
}
"""IPOPT options refused whatever their value, with the reason."""

INT_RANGE = (-(2**31), 2**31 - 1)
"""IPOPT's integer options are C ints: a larger value would wrap (max_iter = 1e20 became 0
iterations), so it is refused."""


@dataclass(frozen=True)
class IpoptOption:
    """One IPOPT option as IPOPT documents it.

    Attributes
    ----------
    name : str
        IPOPT's name of the option.
    kind : str
        ``"real"``, ``"integer"`` or ``"string"``.
    lower, upper : float
        Bounds of a number (-inf, inf when absent).
    lower_strict, upper_strict : bool
        Whether the bounds exclude the value itself (``<`` rather than ``<=``).
    values : tuple of str or None
        Allowed values of a string option; None when any string is allowed.
    """

    name: str
    kind: str
    lower: float = -math.inf
    upper: float = math.inf
    lower_strict: bool = False
    upper_strict: bool = False
    values: tuple[str, ...] | None = None

    def check(self, value, where: str = "--ipopt"):
        """``value`` as IPOPT wants it (int, float or str); raise naming the option (as
        ``where NAME``: the command line's ``--ipopt`` or the API's ``ipopt_options``)."""
        name = f"{where} {self.name}"
        if self.kind == "string":
            text = str(value)
            if self.values is not None and text not in self.values:
                raise InputError(f"{name}: {text!r} is not one of "
                                 f"{', '.join(map(repr, self.values))}")
            return text
        if self.kind == "integer":
            number = check_int_range(name, value, *INT_RANGE)
        else:
            number = check_real(name, value)
            if math.isnan(number):
                raise InputError(f"{name} must be a number, got {value!r}")
        if not self._in_range(number):
            raise InputError(f"{name} must satisfy {self._range()}, got {value!r}")
        return number

    def _in_range(self, number: float) -> bool:
        above = number > self.lower if self.lower_strict else number >= self.lower
        below = number < self.upper if self.upper_strict else number <= self.upper
        return bool(above and below)

    def _range(self) -> str:
        low_op, high_op = ("<" if strict else "<=" for strict in (self.lower_strict,
                                                                   self.upper_strict))
        low = "" if self.lower == -math.inf else f"{self.lower:g} {low_op} "
        high = "" if self.upper == math.inf else f" {high_op} {self.upper:g}"
        return f"{low}{self.name}{high}"


_DOCUMENTATION_SCRIPT = """
import casadi as ca
x = ca.SX.sym("x")
settings = {"ipopt.print_options_documentation": "yes", "ipopt.print_options_mode": "doxygen",
            "ipopt.print_advanced_options": "yes", "ipopt.max_iter": 0, "ipopt.sb": "yes",
            "print_time": False}
ca.nlpsol("ipopt_options", "ipopt", {"x": x, "f": x**2}, settings)(x0=0.0)
"""


def _documentation() -> list[str]:
    """IPOPT's option documentation, printed by IPOPT itself in a child process (IPOPT
    prints from C++, past Python's own streams)."""
    done = subprocess.run([sys.executable, "-c", _DOCUMENTATION_SCRIPT], capture_output=True,
                          text=True, errors="replace", timeout=120, check=False)
    return done.stdout.splitlines()


_NUMBER = r"-?(?:\d+(?:\.\d*)?(?:e[-+]?\d+)?|\d*10<sup>[-+]?\d+</sup>|inf)"


def _number(text: str) -> float:
    power = re.fullmatch(r"(-?)(\d*)10<sup>([-+]?\d+)</sup>", text)
    if power:
        sign, mantissa, exponent = power.groups()
        value = float(mantissa or 1) * 10.0 ** int(exponent)
        return -value if sign else value
    return float(text)


def _parse(lines: list[str]) -> dict[str, IpoptOption]:
    """The options of IPOPT's doxygen-mode documentation."""
    options: dict[str, IpoptOption] = {}
    text = "\n".join(lines)
    for block in re.split(r"\\anchor OPT_", text)[1:]:
        head = re.search(r"<strong>([A-Za-z0-9_]+)</strong>", block)
        kind = re.search(r"this (real|integer|string) option", block)
        if not head or not kind:
            continue
        name, kind = head.group(1), kind.group(1)
        if kind == "string":
            values = tuple(re.findall(r"^ - ([^:\s]+):", block, flags=re.M))
            options[name] = IpoptOption(name, kind, values=None if not values or "*" in values
                                        else values)
            continue
        bounds = re.search(rf"option is (?:({_NUMBER}) (<|&le;) )?{name}(?: (<|&le;) "
                           rf"({_NUMBER}))?(?: and|\.)", block)
        lower, low_op, up_op, upper = bounds.groups() if bounds else (None,) * 4
        options[name] = IpoptOption(
            name, kind, lower=-math.inf if lower is None else _number(lower),
            upper=math.inf if upper is None else _number(upper),
            lower_strict=low_op == "<", upper_strict=up_op == "<")
    return options


@functools.lru_cache(maxsize=1)
def ipopt_options() -> Mapping[str, IpoptOption]:
    """Every option the installed IPOPT documents, by name (read once per process)."""
    options = _parse(_documentation())
    if "max_iter" not in options or "print_level" not in options:
        raise RuntimeError("could not read IPOPT's option list from "
                           "print_options_documentation")
    return options


_PROBE_SCRIPT = """
import sys
import casadi as ca
x = ca.SX.sym("x")
solver = ca.nlpsol("probe", "ipopt", {"x": x, "f": (x - 1)**2},
                   {"ipopt.linear_solver": sys.argv[1], "ipopt.print_level": 0,
                    "ipopt.sb": "yes", "print_time": False})
solver(x0=0.0)
print("LOADED" if solver.stats()["success"] else solver.stats()["return_status"], flush=True)
"""


@functools.cache
def linear_solver_loads(name: str) -> bool:
    """Whether this IPOPT build can load the linear solver ``name`` (IPOPT lists them all,
    and refuses one it cannot load only when an NLP is solved). Tried on a one-variable NLP
    in a child process: some solvers' libraries crash the process that tried them."""
    done = subprocess.run([sys.executable, "-c", _PROBE_SCRIPT, name], capture_output=True,
                          text=True, errors="replace", timeout=120, check=False)
    return "LOADED" in done.stdout.split()


def _bool(name: str, value, where: str) -> bool:
    text = str(value).strip().lower()
    if text in ("1", "true", "yes"):
        return True
    if text in ("0", "false", "no"):
        return False
    raise InputError(f"{where} {name} must be true or false, got {value!r}")


def check_ipopt_options(options: Mapping[str, object], where: str = "--ipopt") -> dict:
    """Check IPOPT options against IPOPT's own list; return them as IPOPT wants them.

    The one check of the command line's ``--ipopt`` and of the API's ``ipopt_options``
    (:func:`ocp.solve.solve`).

    Parameters
    ----------
    options : mapping
        Option name (with or without ``ipopt.``) to value (int, float or str as parsed).
    where : str
        How messages name the options' origin (``--ipopt``, ``ipopt_options``).

    Raises
    ------
    InputError
        An unknown option (with the nearest known names), a value of the wrong type, out of
        range or not among the allowed values, or ``print_level`` above
        :data:`MAX_PRINT_LEVEL`.
    """
    if not isinstance(options, Mapping):
        raise InputError(f"{where} must be a mapping of option names to values, got "
                         f"{type(options).__name__}")
    known = ipopt_options()
    checked = {}
    for given, value in options.items():
        if not isinstance(given, str):
            raise InputError(f"{where}: option names are strings, got {given!r}")
        name = given.removeprefix("ipopt.")
        if name in CASADI_OPTIONS:
            checked[name] = _bool(name, value, where)
            continue
        if name in REFUSED_OPTIONS:
            raise InputError(f"{where} {name} is not accepted: {REFUSED_OPTIONS[name]}")
        if name not in known:
            near = difflib.get_close_matches(name, [*known, *CASADI_OPTIONS], n=3)
            hint = f" (did you mean {', '.join(near)}?)" if near else ""
            raise InputError(f"{where} {given}: IPOPT has no such option{hint}")
        checked[name] = known[name].check(value, where)
    solver = checked.get("linear_solver")
    if solver is not None and not linear_solver_loads(solver):
        raise InputError(f"{where} linear_solver: {solver!r} is one of IPOPT's linear solvers, "
                         f"but this IPOPT build cannot load it (leave the option out for IPOPT's "
                         f"default)")
    level = checked.get("print_level")
    if level is not None and level > MAX_PRINT_LEVEL:
        raise InputError(f"{where} print_level = {level}: at most {MAX_PRINT_LEVEL} (IPOPT's "
                         f"iteration table); higher levels print gigabytes per solve")
    return checked
