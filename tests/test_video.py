"""Rendering an episode, saving it, and reading a finished run back (erl.load, the video
command)."""

import subprocess
import sys

import imageio.v2 as imageio
import numpy as np
import pytest

import erl_lite as erl


def test_an_episode_renders_to_frames_and_to_mp4_and_gif(tmp_path):
    frames, episode_return = erl.render_episode(
        lambda obs: np.zeros(3), "Hopper-v5", seed=0, width=96, height=64, frame_every=2
    )
    assert frames[0].shape == (64, 96, 3) and frames[0].dtype == np.uint8
    # the same episode without rendering: the same return and length
    env = erl.make_env("Hopper-v5")
    obs, _ = env.reset(seed=0)
    total, length, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(np.zeros(3))
        total, length, done = total + reward, length + 1, terminated or truncated
    assert episode_return == pytest.approx(total) and len(frames) == 1 + length // 2
    assert frames[0].std() > 0  # a picture, not a blank frame
    mp4 = erl.save_video(frames, tmp_path / "hopper.mp4")
    gif = erl.save_video(frames, tmp_path / "hopper.gif")
    assert len(imageio.mimread(gif)) == len(frames)
    assert imageio.get_reader(mp4).count_frames() == len(frames)
    with pytest.raises(ValueError, match=r"\.mp4 or a \.gif"):
        erl.save_video(frames, tmp_path / "hopper.avi")
    with pytest.raises(ValueError, match="unknown environment id"):
        erl.render_episode(lambda obs: obs, "Hoper-v5")


def test_a_finished_run_loads_back_and_its_video_command_renders_it(tmp_path):
    out = tmp_path / "run"
    trained = erl.train(
        "td3",
        "InvertedPendulum-v5",
        steps=300,
        seed=0,
        out=out,
        progress=False,
        start_steps=100,
        eval_every=150,
        eval_episodes=2,
        hidden_sizes=(16, 16),
    )
    loaded = erl.load(out)
    assert loaded.config == trained.config and loaded.curve.equals(trained.curve)
    obs = np.linspace(-0.1, 0.1, 4, dtype=np.float32)
    assert np.allclose(loaded.policy(obs), trained.policy(obs))
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "erl_lite",
            "video",
            str(out),
            "--out",
            str(tmp_path / "v.mp4"),
            "--max-steps",
            "50",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert (
        "td3 on InvertedPendulum-v5" in result.stdout
        and (tmp_path / "v.mp4").stat().st_size > 1000
    )
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not a run directory"):
        erl.load(tmp_path / "empty")
