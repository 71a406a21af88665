"""``run_ocp.py animate``: a GIF that animates, from a tiny solve folder made here by the
``poe-ocp`` console entry (so that ``poe-ocp solve`` is exercised end to end too)."""

import sys

import numpy as np
import pytest
from PIL import Image

from ocp.cli import console, main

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
    gif = tmp_path / "swing.gif"
    assert main(["animate", "--solution", str(solve_folder), "--out", str(gif),
                 "--frames", "12", "--dpi", "40", "--quiet"]) == 0
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.is_animated and image.n_frames == 12
    frames = frames_of(gif)
    moved = [np.abs(a - b).sum() > 0 for a, b in zip(frames, frames[1:], strict=False)]
    assert all(moved)  # the pendulum swings: every frame differs from the one before


def test_pull_in_and_let_out_are_coloured(solve_folder, tmp_path):
    """The optimum pulls in and lets out: bluish (pull-in) and reddish (let-out) pixels both
    appear over the animation, beside the grey and black of the rest."""
    gif = tmp_path / "swing.gif"
    assert main(["animate", "--solution", str(solve_folder), "--out", str(gif),
                 "--frames", "24", "--dpi", "60", "--quiet"]) == 0
    r, g, b = np.concatenate([f.reshape(-1, 3) for f in frames_of(gif)]).T
    assert ((b - r > 60) & (b - g > 20)).sum() > 20  # tab:blue is (31, 119, 180)
    assert ((r - b > 60) & (r - g > 60)).sum() > 20  # tab:red is (214, 39, 40)


@pytest.mark.parametrize("argv, match", [
    (["--out", "swing.png"], "--out must name a .gif file"),
    (["--frames", "1"], "--frames must be an integer in [2, 2000], got 1"),
])
def test_bad_options_are_refused(solve_folder, tmp_path, capsys, argv, match):
    out = ["--out", str(tmp_path / "x.gif")] if argv[0] != "--out" else []
    assert main(["animate", "--solution", str(solve_folder), *out, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
    assert not list(tmp_path.iterdir())


def test_a_folder_without_a_solution_is_refused(tmp_path, capsys):
    assert main(["animate", "--solution", str(tmp_path), "--out",
                 str(tmp_path / "x.gif")]) == 2
    assert "no solution.csv" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists()
