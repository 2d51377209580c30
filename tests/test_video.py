"""``jerkadm video``: an mp4 of one episode, the robot beside the live parameters and f_hat_c."""

from __future__ import annotations

import os

import numpy as np
import pytest

from agents import cli
from agents.common.errors import USAGE_EXIT
from agents.evaluation.video import DEFAULT_FPS, FRAME_HEIGHT, FRAME_WIDTH, PANEL_WIDTH

pytestmark = pytest.mark.skipif(
    os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"),
    reason="no offscreen OpenGL backend (tests/conftest.py found neither egl nor osmesa)",
)
#: Simulated seconds of the test episodes.
SECONDS = 1.0


def read_video(path) -> tuple[list[np.ndarray], float]:
    import imageio.v2 as imageio

    reader = imageio.get_reader(str(path))
    try:
        return [np.asarray(f) for f in reader], float(reader.get_meta_data()["fps"])
    finally:
        reader.close()


def test_params_video_of_one_second(tmp_path, capsys):
    out = tmp_path / "videos" / "episode.mp4"
    code = cli.main(
        [
            "video",
            "--params",
            "table1",
            "--env",
            "jerkadm/PoleContact-v0",
            "--seed",
            "3",
            "--seconds",
            str(SECONDS),
            "--out",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    assert f"{int(SECONDS * DEFAULT_FPS)} frames" in capsys.readouterr().out
    frames, fps = read_video(out)
    assert fps == DEFAULT_FPS
    assert len(frames) == int(SECONDS * DEFAULT_FPS)
    assert frames[0].shape == (FRAME_HEIGHT, FRAME_WIDTH + PANEL_WIDTH, 3)
    picture, panel = frames[-1][:, :FRAME_WIDTH], frames[-1][:, FRAME_WIDTH:]
    assert picture.std() > 10 and panel.std() > 10  # a scene and a drawn panel, not blank
    # the panel is live: its text and traces change from frame to frame
    assert np.abs(frames[0][:, FRAME_WIDTH:].astype(int) - panel.astype(int)).mean() > 1


def test_policy_video_has_one_frame_per_decision(tmp_path, tiny_run, capsys):
    out = tmp_path / "policy.mp4"
    assert cli.main(["video", "--policy", tiny_run, "--seconds", str(SECONDS), "--out", str(out)]) == 0
    frames, fps = read_video(out)
    assert fps == 10 and len(frames) == int(SECONDS * 10)  # the env step is 0.1 s


def test_video_mistakes_are_one_line(tmp_path, tiny_run, capsys):
    out = str(tmp_path / "x.mp4")
    for argv, fragment in [
        (["--params", "tabel1"], "--params must be one of table1, simplejerk, linear"),
        (["--params", "table1", "--fps", "7"], "--fps must divide 500 Hz"),
        (["--policy", tiny_run, "--fps", "25"], "--fps goes with --params"),
        (["--policy", str(tmp_path / "none")], "run directory not found"),
        (["--params", "table1", "--env", "jerkadm/Nope-v0"], "unknown env id"),
    ]:
        assert cli.main(["video", *argv, "--out", out]) == USAGE_EXIT
        err = capsys.readouterr().err
        assert err.startswith("jerkadm video: error: ") and fragment in err, err
    assert not os.path.exists(out)
