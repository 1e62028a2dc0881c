"""The command line, and resume after a killed process."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd

COLUMNS = ["steps", "return_mean", "return_std"]


def command(out, steps=3000):
    return [
        sys.executable,
        "-m",
        "erl_lite",
        "run",
        "td3",
        "Pendulum-v1",
        "--steps",
        str(steps),
        "--seed",
        "0",
        "--out",
        str(out),
        "--eval-every",
        "500",
        "--eval-episodes",
        "2",
        "--start-steps",
        "200",
        "--hidden-sizes",
        "32",
        "32",
        "--batch-size",
        "64",
        "--no-progress",
    ]


def run_cli(*args, **kwargs):
    return subprocess.run(
        [sys.executable, "-m", "erl_lite", *args],
        capture_output=True,
        text=True,
        timeout=300,
        **kwargs,
    )


def test_killed_run_resumes_into_one_curve_with_no_gap_and_no_duplicate(tmp_path):
    reference = subprocess.run(
        command(tmp_path / "reference"), capture_output=True, text=True, timeout=600
    )
    assert reference.returncode == 0, reference.stderr
    expected = pd.read_csv(tmp_path / "reference" / "curve.csv")
    assert expected["steps"].tolist() == list(range(0, 3001, 500))

    out = tmp_path / "killed"
    process = subprocess.Popen(
        command(out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 300
    while time.time() < deadline:  # kill it once it has a checkpoint past step 1000
        if (
            (out / "curve.csv").exists()
            and len(pd.read_csv(out / "curve.csv")) >= 4
            and (out / "checkpoint.pt").exists()
        ):
            break
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert not (out / "done").exists(), "the run finished before it could be killed"

    resumed = subprocess.run(command(out), capture_output=True, text=True, timeout=600)
    assert resumed.returncode == 0, resumed.stderr
    curve = pd.read_csv(out / "curve.csv")
    assert (
        curve["steps"].is_unique
        and curve["steps"].tolist() == expected["steps"].tolist()
    )
    # the same run, as if never killed
    pd.testing.assert_frame_equal(curve[COLUMNS], expected[COLUMNS])

    # a finished run: the same command does nothing
    mtime = (out / "curve.csv").stat().st_mtime_ns
    again = subprocess.run(command(out), capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and (out / "curve.csv").stat().st_mtime_ns == mtime
    assert "3000" in again.stdout


def test_cli_writes_the_run_directory_and_prints_the_curve(tmp_path):
    out = tmp_path / "run"
    result = run_cli(
        "run",
        "sac",
        "Pendulum-v1",
        "--steps",
        "300",
        "--out",
        str(out),
        "--eval-every",
        "150",
        "--eval-episodes",
        "1",
        "--hidden-sizes",
        "16",
        "16",
        "--start-steps",
        "100",
        "--autotune-alpha",
        "--no-progress",
    )
    assert result.returncode == 0, result.stderr
    assert {"config.json", "curve.csv", "checkpoint.pt", "policy.pt", "done"} <= {
        p.name for p in out.iterdir()
    }
    assert "return_mean" in result.stdout and "300" in result.stdout
    config = pd.read_json(out / "config.json", typ="series")
    assert config["autotune_alpha"] is True or config["autotune_alpha"] == True  # noqa: E712
    assert list(config["hidden_sizes"]) == [16, 16]


def test_cli_errors_are_clear_and_write_nothing(tmp_path):
    out = tmp_path / "run"
    bad_algo = run_cli("run", "td4", "Pendulum-v1", "--steps", "100", "--out", str(out))
    assert (
        bad_algo.returncode == 2
        and "unknown algorithm 'td4'; valid: reinforce, ddpg, td3, sac"
        in bad_algo.stderr
    )
    bad_flag = run_cli(
        "run",
        "sac",
        "Pendulum-v1",
        "--steps",
        "100",
        "--out",
        str(out),
        "--policy-delay",
        "3",
    )
    assert (
        bad_flag.returncode == 2
        and "unknown hyperparameter 'policy_delay' for sac" in bad_flag.stderr
    )
    bad_steps = run_cli("run", "td3", "Pendulum-v1", "--steps", "0", "--out", str(out))
    assert (
        bad_steps.returncode == 2
        and "steps must be a positive integer" in bad_steps.stderr
    )
    assert not out.exists()


def test_help_lists_the_hyperparameters():
    result = run_cli("run", "--help", env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 0
    for flag in (
        "--eval-every",
        "--start-steps",
        "--batch-size",
        "--policy-delay",
        "--autotune-alpha",
        "--hidden-sizes",
    ):
        assert flag in result.stdout


def test_cli_runs_a_hybrid_and_writes_its_generations(tmp_path):
    out = tmp_path / "cem"
    result = run_cli(
        "run",
        "cem-td3",
        "Pendulum-v1",
        "--steps",
        "1200",
        "--out",
        str(out),
        "--pop-size",
        "4",
        "--hidden-sizes",
        "16",
        "--eval-episodes",
        "1",
        "--start-steps",
        "400",
        "--batch-size",
        "32",
        "--no-progress",
    )
    assert result.returncode == 0, result.stderr
    # 4 actors x 200-step episodes: generation 1 is pure CEM (800 steps), generation 2
    # trains two actors and is cut by the budget after 400 steps
    generations = pd.read_csv(out / "generations.csv")
    assert generations["generation"].tolist() == [1] * 4 + [2] * 4
    assert generations["origin"].tolist() == ["cem"] * 4 + [
        "trained",
        "trained",
        "cem",
        "cem",
    ]
    assert pd.read_csv(out / "curve.csv")["steps"].tolist() == [0, 800, 1200]
    bad = run_cli(
        "run",
        "cem-td3",
        "Pendulum-v1",
        "--steps",
        "100",
        "--out",
        str(tmp_path / "x"),
        "--eval-every",
        "10",
    )
    assert (
        bad.returncode == 2
        and "unknown hyperparameter 'eval_every' for cem-td3" in bad.stderr
    )
