"""``run_ocp.py animate``: a GIF that animates, from a tiny solve folder made here by the
``poe-ocp`` console entry (so that ``poe-ocp solve`` is exercised end to end too), written
as a result folder (swapped in whole, nothing left behind by a refusal or an interrupt)."""

import json
import os
import signal
import sys

import numpy as np
import pytest
from matplotlib.animation import PillowWriter
from PIL import Image

from study.cli import console, main
from study.folders import MARKER

pytestmark = pytest.mark.slow  # end to end: solves, subprocesses, whole commands

TINY_TOML = "[horizon]\nduration = 8.0\n\n[method]\nintervals = 40\n"


@pytest.fixture(scope="module")
def solve_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("animate")
    config = root / "tiny.toml"
    config.write_text(TINY_TOML)
    argv = sys.argv
    sys.argv = ["poe-ocp", "--quiet", "solve", "--config", str(config), "--out",
                str(root / "solve")]
    try:
        assert console() == 0
    finally:
        sys.argv = argv
    return root / "solve"


def frames_of(path) -> list[np.ndarray]:
    with Image.open(path) as image:
        frames = []
        for k in range(image.n_frames):
            image.seek(k)
            frames.append(np.asarray(image.convert("RGB"), dtype=int))
    return frames


def test_poe_ocp_solve_wrote_the_tables_animate_reads(solve_folder):
    for name in ("solution.csv", "comparison.csv", "comparison_trajectories.csv",
                 "summary.json"):
        assert (solve_folder / name).is_file()


def test_animate_writes_a_gif_with_moving_frames(solve_folder, tmp_path):
    out = tmp_path / "animate"
    assert main(["animate", "--solution", str(solve_folder), "--out", str(out),
                 "--frames", "12", "--dpi", "40", "--quiet"]) == 0
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "animate_config.json",
                                                      "animate_timing.json", "swing.gif"]
    config = json.loads((out / "animate_config.json").read_text())
    assert config["frames"] == 12 and len(config["panels"]) == 2
    gif = out / "swing.gif"
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.is_animated and image.n_frames == 12
    frames = frames_of(gif)
    moved = [np.abs(a - b).sum() > 0 for a, b in zip(frames, frames[1:], strict=False)]
    assert all(moved)  # the pendulum swings: every frame differs from the one before


def test_pull_in_and_let_out_are_coloured(solve_folder, tmp_path):
    """The optimum pulls in and lets out: bluish (pull-in) and reddish (let-out) pixels both
    appear over the animation, beside the grey and black of the rest."""
    out = tmp_path / "animate"
    assert main(["animate", "--solution", str(solve_folder), "--out", str(out),
                 "--frames", "24", "--dpi", "60", "--quiet"]) == 0
    r, g, b = np.concatenate([f.reshape(-1, 3) for f in frames_of(out / "swing.gif")]).T
    assert ((b - r > 60) & (b - g > 20)).sum() > 20  # tab:blue is (31, 119, 180)
    assert ((r - b > 60) & (r - g > 60)).sum() > 20  # tab:red is (214, 39, 40)


@pytest.mark.parametrize("argv, match", [
    (["--out", "swing.gif"], "--out names the output folder (the GIF is swing.gif in it)"),
    (["--frames", "1"], "--frames must be an integer in [2, 2000], got 1"),
    (["--dpi", "1000"], "--dpi must be an integer in [20, 300], got 1000"),
])
def test_bad_options_are_refused(solve_folder, tmp_path, capsys, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    out = ["--out", "a"] if argv[0] != "--out" else []
    assert main(["animate", "--solution", str(solve_folder), *out, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
    assert not list(tmp_path.iterdir())


def test_a_folder_without_a_solution_is_refused(tmp_path, capsys):
    assert main(["animate", "--solution", str(tmp_path), "--out", str(tmp_path / "a")]) == 2
    assert "no solution.csv" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_an_interrupt_while_drawing_leaves_the_previous_animation(solve_folder, tmp_path,
                                                                  monkeypatch, capsys):
    """SIGINT landing inside a frame's rendering waits for the frame, stops the writer,
    exits 130 and keeps the previous result folder byte for byte, with no staging left."""
    out = tmp_path / "animate"
    argv = ["animate", "--solution", str(solve_folder), "--out", str(out), "--dpi", "30",
            "--quiet", "--frames"]
    assert main([*argv, "6"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    grab, frames, drawn = PillowWriter.grab_frame, [], []

    def interrupted_grab(self, **kwargs):
        frames.append(len(frames))
        if len(frames) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # lands while this frame is rendered
        grab(self, **kwargs)
        drawn.append(len(drawn))

    monkeypatch.setattr(PillowWriter, "grab_frame", interrupted_grab)
    assert main([*argv, "12"]) == 130
    assert capsys.readouterr().err.strip() == "interrupted"
    assert len(frames) == len(drawn) == 2  # the frame finished, the next never started
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["animate"]


def test_the_study_checks_animate_before_the_solve_it_reads_exists(tmp_path):
    """``all`` checks every part first: animate's options and folder, but not yet the solve
    folder its solve part is about to write; without the solve part it is required."""
    from models.checks import InputError
    from study.cli import build_parser
    from study.commands.all import check

    parser = build_parser("all")
    study = parser.parse_args(["all", "--out", str(tmp_path / "study")])
    assert check(study)[:3] == ["paper", "solve", "animate"]
    alone = parser.parse_args(["all", "--skip", "solve", "--out", str(tmp_path / "study")])
    with pytest.raises(InputError, match="no solution.csv"):
        check(alone)
    assert not list(tmp_path.iterdir())


def test_the_study_leaves_animate_out_when_its_solve_failed(tmp_path, monkeypatch, capsys):
    import study.commands.solve

    monkeypatch.setattr(study.commands.solve, "run", lambda args: 1)
    skip = [arg for part in ("paper", "mathieu", "sweep", "poe") for arg in ("--skip", part)]
    assert main(["all", *skip, "--out", str(tmp_path / "study")]) == 1
    assert sorted(p.name for p in (tmp_path / "study").iterdir()) == ["REPORT.md"]
    assert "animate == skipped: the solve part failed" in capsys.readouterr().err
