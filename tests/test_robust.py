"""The robustness study: rigs drawn as the issue says, the refusals at the door, the cache of
its solves, and (slow) the command end to end on a small problem, every gain re-simulated
from robust_arcs.csv."""

import json
import math
from collections import namedtuple

import numpy as np
import pandas as pd
import pytest

from models.checks import InputError
from models.closed_loop import Rig, replay_arcs
from study.cli import main
from study.config import EXAMPLE_CONFIG, load_config
from study.robust import draw_rigs, rig_problem

Arc = namedtuple("Arc", "start duration u")
Result = namedtuple("Result", "success status message resimulated_gain arcs")

SMALL = """[pendulum]
length = 2.0
theta = 0.2
[horizon]
duration = 8.0
[method]
intervals = 80
"""


def test_rigs_are_drawn_around_the_nominal_one():
    problem = load_config(EXAMPLE_CONFIG)[0]
    rigs = draw_rigs(problem, 400, seed=5, subset=30)  # the subset is drawn like the rest
    nominal = rigs[0]
    assert (nominal.theta0, nominal.length, nominal.g) == (0.2, 10.0, 9.81)
    assert nominal.damping == nominal.drag == nominal.delay == 0.0
    assert math.isinf(nominal.max_acceleration)
    theta = np.array([r.theta0 for r in rigs[1:]])
    assert theta.min() >= 0.18 and theta.max() <= 0.22 and np.ptp(theta) > 0.035
    assert all(abs(r.length - 10.0) <= 0.05 and abs(r.g / 9.81 - 1) <= 0.005 for r in rigs)
    lossy = rigs[1:]
    assert max(r.damping for r in lossy) <= 0.01 and max(r.drag for r in lossy) <= 0.01
    assert min(r.damping for r in lossy) < 0.001 and max(r.damping for r in lossy) > 0.009
    assert all(0.0 <= r.delay <= 0.02 and r.max_acceleration >= 5.0 for r in rigs)
    assert all(r.noise == 1e-3 for r in rigs)


def test_a_lossy_rig_is_refused_by_a_problem_without_losses():
    problem = load_config(EXAMPLE_CONFIG)[0]
    assert rig_problem(problem, Rig(theta0=0.19)).pendulum.theta == 0.19
    fields = {"damping", "drag"} & set(type(problem.pendulum).__dataclass_fields__)
    if not fields:
        with pytest.raises(InputError, match="damping"):
            rig_problem(problem, Rig(damping=0.004))


@pytest.mark.slow
def test_the_study_end_to_end_re_simulates_every_gain(tmp_path):
    config = tmp_path / "small.toml"
    config.write_text(SMALL)
    out = tmp_path / "robust"
    status = main(["robust", "--quiet", "--config", str(config), "--rigs", "4", "--subset",
                   "1", "--seed", "3", "--out", str(out)])
    assert status == 0
    frame = pd.read_csv(out / "robust.csv")
    arcs = pd.read_csv(out / "robust_arcs.csv")
    summary = json.loads((out / "robust_summary.json").read_text())
    assert list(frame.columns[:12]) == ["rig", "law", "theta0", "length", "g", "damping",
                                        "drag", "noise", "delay", "max_acceleration", "gain",
                                        "verified"]
    assert set(frame.law) == {"open_loop", "feedback", "heuristic", "reoptimised"}
    for row in frame.itertuples():
        rig = Rig(theta0=row.theta0, length=row.length, g=row.g, damping=row.damping,
                  drag=row.drag, max_acceleration=row.max_acceleration)
        command = arcs[(arcs.rig == row.rig) & (arcs.law == row.law)]
        replay = replay_arcs(command, rig)  # from the file: its 10 digits
        assert replay["gain"] == pytest.approx(row.gain, rel=1e-6)
        assert np.all(np.abs(command["a"]) <= row.max_acceleration * (1 + 1e-9))
    assert frame.verified.all()
    nominal = frame[(frame.rig == 0) & (frame.law == "open_loop")].gain.iloc[0]
    assert summary["nominal_optimum"] == pytest.approx(nominal, rel=1e-6)
    assert (out / "robust.png").stat().st_size > 0 and (out / "policy.csv").is_file()


def test_a_rigs_solve_is_cached_on_its_problem_and_the_code(tmp_path, monkeypatch):
    import ocp
    from study.robust import cached_solve

    problem, method = load_config(EXAMPLE_CONFIG)
    calls = []

    def fake_solve(p, m):
        calls.append(p.pendulum.damping)
        arcs = [Arc(0.0, 1.5, -0.4), Arc(1.5, 58.5, 0.8)]
        return Result(p.pendulum.damping < 0.009, "Solve_Succeeded", "ok",
                      10.0 + p.pendulum.damping, arcs)

    monkeypatch.setattr(ocp, "solve", fake_solve)
    first = cached_solve(rig_problem(problem, Rig(damping=0.004)), method, tmp_path, "v1")
    again = cached_solve(rig_problem(problem, Rig(damping=0.004)), method, tmp_path, "v1")
    assert calls == [0.004] and again == first and again.arcs[1].u == 0.8
    cached_solve(rig_problem(problem, Rig(damping=0.005)), method, tmp_path, "v1")
    cached_solve(rig_problem(problem, Rig(damping=0.004)), method, tmp_path, "v2")
    failed = [cached_solve(rig_problem(problem, Rig(damping=0.0095)), method, tmp_path, "v1")
              for _ in range(2)]
    assert calls == [0.004, 0.005, 0.004, 0.0095, 0.0095]  # a failure is never cached
    assert not failed[0].success and len(list(tmp_path.glob("*.json"))) == 3
