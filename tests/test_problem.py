"""Configuration: defaults, TOML keys, and bad input refused at the door with its name."""

import math

import pytest

from models.checks import InputError
from ocp.problem import Collocation, Problem, config_from_dict, config_to_dict
from study.config import EXAMPLE_CONFIG, load_config, with_override


def test_example_config_is_the_defaults():
    problem, method = load_config(EXAMPLE_CONFIG)
    assert problem == Problem()
    assert method == Collocation()
    assert problem.limits.max_descent_rate == math.inf


def test_round_trip_through_dict():
    problem, method = load_config(EXAMPLE_CONFIG)
    assert config_from_dict(config_to_dict(problem, method)) == (problem, method)


def test_missing_keys_take_defaults():
    problem, method = config_from_dict({"pendulum": {"theta": 0.5}})
    assert problem.pendulum.theta == 0.5 and problem.pendulum.length == 10.0
    assert method.intervals == 400


@pytest.mark.parametrize("config, match", [
    ({"pendulum": {"lenght": 3.0}}, r"unknown key in \[pendulum\]: lenght"),
    ({"solver": {}}, r"unknown key in the configuration: solver"),
    ({"pendulum": {"length": "ten"}}, r"pendulum.length must be a number, got 'ten'"),
    ({"method": {"intervals": 40.5}}, r"method.intervals must be an integer, got 40.5"),
    ({"method": {"scheme": "gauss"}}, r"method.scheme must be one of 'radau', 'legendre'"),
    ({"method": {"degree": 12}}, r"method.degree must be an integer in \[1, 9\], got 12"),
    ({"pendulum": {"length": -1.0}}, r"pendulum.length must be positive, got -1.0"),
    ({"pendulum": {"theta": -math.pi}}, r"pendulum.theta must lie in \(-pi, pi\] rad, got -3.14"),
    ({"pendulum": {"theta": -4.0}}, r"pendulum.theta must lie in \(-pi, pi\] rad, got -4.0"),
    ({"pendulum": {"theta": math.pi}}, r"cable tension .* = -9.81 m/s\^2 is below "
                                        r"limits.min_tension = 0.0"),
    ({"pendulum": {"theta": 2.0}}, r"below limits.min_tension = 0.0 m/s\^2 \(pendulum.theta = 2.0"),
    ({"pendulum": {"theta": 1.0}, "limits": {"max_angle": 0.5}},
     r"\|pendulum.theta\| = 1.0 rad, beyond limits.max_angle = 0.5"),
    ({"limits": {"max_angle": -1.0}}, r"limits.max_angle must be positive, got -1.0"),
    ({"limits": {"max_angle": math.nan}}, r"limits.max_angle must be a number, got nan"),
    ({"limits": {"min_tension": math.nan}}, r"limits.min_tension must be a number, got nan"),
    ({"limits": {"min_tension": math.inf}}, r"limits.min_tension must not be \+inf"),
    ({"pendulum": {"theta": 0.3, "omega": 0.1}, "limits": {"min_tension": 9.5}},
     r"tension .* = 9.47.* is below limits.min_tension = 9.5"),
    ({"pendulum": {"theta": math.nan}}, r"pendulum.theta must be a finite number, got nan"),
    ({"pendulum": {"theta": 0.0, "omega": 0.0}}, r"no angular energy"),
    ({"horizon": {"duration": 0.0}}, r"horizon.duration must be positive, got 0.0"),
    ({"limits": {"min_length": 12.0}}, r"pendulum.length = 10.0 lies outside"),
    ({"limits": {"min_descent_rate": 0.9}},
     r"limits.min_descent_rate = 0.9 exceeds limits.let_speed = 0.8"),
    ({"limits": {"min_descent_rate": 0.1, "max_descent_rate": 0.05}},
     r"limits.min_descent_rate = 0.1 exceeds limits.max_descent_rate = 0.05"),
    ({"limits": {"min_descent_rate": 0.1, "stroke": 2.0}},
     r"limits.stroke = 2.0 m is less than the 6 m of cable travel"),
    ({"limits": {"min_descent_rate": 0.5, "max_length": 20.0}}, r"the descent bounds need r\(T\)"),
    ({"limits": {"stroke": -1.0}}, r"limits.stroke must be non-negative, got -1.0"),
    ({"limits": {"pull_speed": math.nan}}, r"limits.pull_speed must be a number, got nan"),
])
def test_bad_config_is_refused_naming_key_and_value(config, match):
    with pytest.raises(InputError, match=match):
        config_from_dict(config)


def test_rigid_rod_admits_a_release_above_the_pivot():
    problem, _ = config_from_dict({"pendulum": {"theta": math.pi},
                                   "limits": {"min_tension": -math.inf, "max_angle": math.inf}})
    assert problem.pendulum.theta == math.pi
    assert not problem.limits.taut and not problem.limits.bounds_angle


def test_override_rejects_unknown_key():
    with pytest.raises(InputError, match=r"unknown key in \[limits\]: strok"):
        with_override({}, "limits.strok", 1.0)
    assert with_override({}, "limits.stroke", 2.0) == {"limits": {"stroke": 2.0}}


def test_missing_file_is_refused(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_config(tmp_path / "absent.toml")


def test_invalid_toml_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[pendulum\nlength = 1\n")
    with pytest.raises(InputError, match="not valid TOML"):
        load_config(path)
