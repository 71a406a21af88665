"""The ``paper`` subcommand: refuses bad input with one line and exit 2, and writes the
documented files, whose contents are checked against the laws they claim to follow."""

import json

import numpy as np
import pandas as pd
import pytest

from models.checks import InputError
from models.paper import PaperSetup
from study.cli import main

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands


def test_unknown_option_exits_non_zero_with_one_line(capsys):
    try:  # argparse's SystemExit, or main's return value if it catches that
        status = main(["paper", "--no-such-option", "3"])
    except SystemExit as exc:
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2
    assert err.count("\n") == 1 and "--no-such-option" in err and "Traceback" not in err


@pytest.mark.parametrize("kwargs, match", [
    ({"r0": -5.0}, "r0 must be positive, got -5.0"),
    ({"grid": 1}, "grid must be an integer >= 2"),
    ({"map_horizon": 0.0}, "map_horizon must be positive"),
])
def test_setup_refuses_bad_values(kwargs, match):
    with pytest.raises(InputError, match=match):
        PaperSetup(**kwargs)


def test_paper_command_writes_every_output(tmp_path):
    out = tmp_path / "paper"
    assert main(["paper", "--quiet", "--out", str(out), "--grid", "2"]) == 0
    for name in ("uniform_lengthening", "uniform_horizontal", "extended_period",
                 "extended_path", "impulse_period", "impulse_runs", "energy_map",
                 "over_the_top"):
        assert (out / f"{name}.png").stat().st_size > 10_000
    uniform = pd.read_csv(out / "uniform.csv")
    assert list(uniform.columns) == ["t", "theta", "omega", "r", "x", "y"]
    np.testing.assert_allclose(uniform["r"], 10.0 + 0.1 * uniform["t"], atol=1e-8)
    np.testing.assert_allclose(uniform["x"], uniform["r"] * np.sin(uniform["theta"]),
                               atol=1e-8)
    assert uniform["t"].iloc[-1] == pytest.approx(200.0)
    impulses = pd.read_csv(out / "impulses.csv")
    assert list(impulses.columns) == ["p_pull", "p_let", "t", "theta", "omega", "r", "u"]
    assert impulses.groupby(["p_pull", "p_let"]).ngroups == 4
    energy = pd.read_csv(out / "energy_map.csv")
    assert list(energy.columns) == ["p_pull", "p_let", "energy_ratio"] and len(energy) == 4
    over = pd.read_csv(out / "over_the_top.csv")
    assert list(over.columns) == ["run", "t", "theta", "omega", "r", "u", "x", "y",
                                  "energy_to_top"]
    summary = pd.read_csv(out / "over_the_top_summary.csv")
    assert summary["crossed"].all() and (summary["t_cross"] < summary["t_first_turn"]).all()
    config = json.loads((out / "paper_config.json").read_text())
    assert config["setup"]["grid"] == 2 and config["setup"]["dt"] == 1e-3
    assert config["setup"]["theta0"] == 1.0 and config["setup"]["r0"] == 10.0
    assert all(run["success"] for run in config["runs"])
