"""Faults a user meets: each is a one-line error naming the file or value, and nothing
is lost."""

import errno
import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
import torch
from toy_envs import FAST, PointEnv

import erl_lite as erl
from erl_lite import __main__ as cli
from erl_lite import rundir
from erl_lite.stats import final_performance

POINT = functools.partial(PointEnv)
CURVE = ["steps", "return_mean", "return_std"]


def train(out, steps=400, env=POINT, **kwargs):
    return erl.train(
        "td3", env, steps=steps, seed=0, out=out, progress=False, **{**FAST, **kwargs}
    )


def interrupted(out):
    """A run directory whose run stopped at step 250 (a NaN reward), with its
    checkpoint."""
    with pytest.raises(erl.NonFiniteEnvError):
        train(out, env=functools.partial(PointEnv, nan_reward_at=250))
    return out / "checkpoint.pt"


@pytest.fixture(scope="module")
def full_curve():
    return erl.train("td3", POINT, steps=400, seed=0, progress=False, **FAST).curve


# -- writing
# --------------------------------------------------------------------------------


def test_a_read_only_out_is_one_line_naming_it(tmp_path, monkeypatch, capsys):
    def read_only(self, *args, **kwargs):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS), str(self))

    monkeypatch.setattr(Path, "mkdir", read_only)
    code = cli.main(
        [
            "run",
            "td3",
            "Pendulum-v1",
            "--steps",
            "100",
            "--out",
            str(tmp_path / "ro" / "run"),
            "--no-progress",
        ]
    )
    err = capsys.readouterr().err
    assert (
        code == 1
        and err.count("\n") == 1
        and "cannot write" in err
        and "ro/run" in err
        and "Read-only file system" in err
    )


def test_a_full_disk_during_a_checkpoint_keeps_the_previous_one(
    tmp_path, monkeypatch, full_curve
):
    out = tmp_path / "run"
    real_save = torch.save
    calls = []

    def save_until_full(obj, f, *args, **kwargs):
        if not isinstance(f, (str, Path)):  # the payload, serialised in memory
            return real_save(obj, f, *args, **kwargs)
        calls.append(f)
        if len(calls) > 2:  # the third checkpoint finds the disk full half-way
            Path(f).write_bytes(b"partial")
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(f))
        return real_save(obj, f, *args, **kwargs)

    monkeypatch.setattr(rundir.torch, "save", save_until_full)
    with pytest.raises(
        erl.RunWriteError,
        match=r"cannot write .*checkpoint.pt: No space left on device; "
        r"what the run wrote before is intact",
    ):
        train(out)
    assert not (out / "checkpoint.pt.tmp").exists()
    step = rundir.load_trusted(out / "checkpoint.pt", rundir.CHECKPOINT_FORMAT)["step"]
    assert 0 < step < 400
    # still full: the same clear error, nothing lost
    with pytest.raises(erl.RunWriteError):
        train(out)
    assert (
        rundir.load_trusted(out / "checkpoint.pt", rundir.CHECKPOINT_FORMAT)["step"]
        >= step
    )
    # space freed: the run resumes and ends as it would have
    monkeypatch.setattr(rundir.torch, "save", real_save)
    pd.testing.assert_frame_equal(train(out).curve[CURVE], full_curve[CURVE])


def test_a_full_disk_during_a_curve_write_is_a_clear_error(
    tmp_path, monkeypatch, full_curve
):
    out = tmp_path / "run"
    real_fsync, calls = os.fsync, []

    def fsync_until_full(fd):
        calls.append(fd)
        if len(calls) == 3:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_fsync(fd)

    monkeypatch.setattr(rundir.os, "fsync", fsync_until_full)
    with pytest.raises(
        erl.RunWriteError, match=r"cannot write .*curve.csv: No space left on device"
    ):
        train(out)
    monkeypatch.setattr(rundir.os, "fsync", real_fsync)
    pd.testing.assert_frame_equal(train(out).curve[CURVE], full_curve[CURVE])


# -- checkpoints and policies that do not fit
# ----------------------------------------------


def rewrite(path, change):
    state = rundir.load_trusted(path, rundir.CHECKPOINT_FORMAT)
    change(state)
    rundir.atomic_torch_save(state, path)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda s: s.pop("rng"), "lacks rng: it is incomplete"),
        (
            lambda s: s["config"].update(gamma=0.5),
            "belongs to another configuration .*gamma: checkpoint 0.5, config.json "
            "0.99",
        ),
        (
            lambda s: s.update(step=10**6),
            "is at step 1,000,000, beyond the budget of 400",
        ),
        (
            lambda s: s["parts"]["agent"]["actor"].update(
                {k: torch.zeros(3) for k in s["parts"]["agent"]["actor"]}
            ),
            "does not fit this run: its agent cannot be restored",
        ),
    ],
)
def test_a_checkpoint_that_does_not_belong_is_refused_and_left_in_place(
    tmp_path, change, message
):
    checkpoint = interrupted(tmp_path / "run")
    rewrite(checkpoint, change)
    before = checkpoint.read_bytes()
    with pytest.raises(erl.CheckpointError, match=message):
        train(tmp_path / "run")
    assert checkpoint.read_bytes() == before


def test_a_checkpoint_whose_budget_differs_still_resumes(tmp_path, full_curve):
    """The budget alone may differ: a run is extended by asking for more steps."""
    checkpoint = interrupted(tmp_path / "run")
    rewrite(checkpoint, lambda s: s["config"].update(steps=300))
    pd.testing.assert_frame_equal(
        train(tmp_path / "run").curve[CURVE], full_curve[CURVE]
    )


def test_corrupted_tensor_bytes_are_caught_by_the_checksum(tmp_path):
    checkpoint = interrupted(tmp_path / "run")
    data = bytearray(checkpoint.read_bytes())
    middle = len(data) // 2  # inside the sealed payload, past every zip header
    data[middle] ^= 0xFF
    checkpoint.write_bytes(bytes(data))
    with pytest.raises(erl.CheckpointError, match="corrupt"):
        train(tmp_path / "run")


def test_a_policy_of_another_network_size_is_refused(tmp_path):
    train(tmp_path / "small", hidden_sizes=(8, 8))
    train(tmp_path / "run")
    (tmp_path / "run" / "policy.pt").write_bytes(
        (tmp_path / "small" / "policy.pt").read_bytes()
    )
    with pytest.raises(
        erl.CheckpointError, match="policy.pt does not fit this run's actor"
    ):
        train(tmp_path / "run")


# -- a finished run whose curve was damaged
# -----------------------------------------------


def test_a_truncated_curve_of_a_finished_run_is_restored_from_its_checkpoint(
    tmp_path, full_curve
):
    train(tmp_path / "run")
    curve = tmp_path / "run" / "curve.csv"
    curve.write_text("\n".join(curve.read_text().splitlines()[:3]) + "\n")
    pd.testing.assert_frame_equal(
        train(tmp_path / "run").curve[CURVE], full_curve[CURVE]
    )
    assert pd.read_csv(curve)["steps"].iloc[-1] == 400


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda c: c.write_text("\n".join(c.read_text().splitlines()[:3]) + "\n"),
            "ends at step 100, not at the budget 400",
        ),
        (lambda c: c.unlink(), "cannot be read"),
    ],
)
def test_a_damaged_curve_without_a_checkpoint_is_refused(tmp_path, damage, message):
    train(tmp_path / "run")
    (tmp_path / "run" / "checkpoint.pt").unlink()  # as in results/: no checkpoints
    damage(tmp_path / "run" / "curve.csv")
    with pytest.raises(erl.CheckpointError, match=message):
        train(tmp_path / "run")
    if (tmp_path / "run" / "curve.csv").exists():  # compare does not rank it either
        _, incomplete = final_performance(erl.load_results(tmp_path), 100)
        assert incomplete == [
            "run (finished, but its curve.csv ends at step 100 of 400: damaged)"
        ]


# -- compare on files that are not what they should be
# -------------------------------------


def a_run(root, name="td3-X-seed0", episodes=10):
    run = root / name
    run.mkdir(parents=True)
    (run / "config.json").write_text(
        json.dumps(
            {
                "algo": "td3",
                "env": "X",
                "seed": 0,
                "steps": 100,
                "eval_episodes": episodes,
            }
        )
    )
    pd.DataFrame(
        {
            "steps": [0, 100],
            "return_mean": [0.0, 1.0],
            "return_std": 0.0,
            "wall_time": 1.0,
        }
    ).to_csv(run / "curve.csv", index=False)
    (run / "done").write_text("")
    return run


@pytest.mark.parametrize(
    "damage, message",
    [
        (
            lambda r: (r / "curve.csv").write_text("a,b\n1,2\n"),
            r"curve.csv is not a learning curve: it lacks the column\(s\) steps",
        ),
        (
            lambda r: (r / "curve.csv").write_bytes(bytes(range(256)) * 4),
            "curve.csv is not a learning curve",
        ),
        (
            lambda r: (r / "curve.csv").write_text(""),
            r"curve.csv is not a learning curve \(EmptyDataError",
        ),
        (
            lambda r: (r / "config.json").write_text("{not json"),
            "config.json is not a run's configuration",
        ),
        (
            lambda r: (r / "config.json").write_text("[]"),
            "config.json is not a run's configuration",
        ),
    ],
)
def test_compare_names_the_file_it_cannot_read(tmp_path, damage, message, capsys):
    damage(a_run(tmp_path))
    with pytest.raises(ValueError, match=message):
        erl.compare(tmp_path)
    assert cli.main(["compare", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1


def test_compare_says_how_many_episodes_the_runs_used(tmp_path):
    a_run(tmp_path, episodes=2)
    assert "the last evaluation (2 episodes)" in erl.compare(tmp_path).caption()


# -- the command line
# ------------------------------------------------------------------------


def test_a_budget_beyond_reason_is_refused_before_training(tmp_path, capsys):
    code = cli.main(
        [
            "run",
            "td3",
            "Pendulum-v1",
            "--steps",
            "99999999999999999999",
            "--out",
            str(tmp_path / "run"),
        ]
    )
    err = capsys.readouterr().err
    assert (
        code == 2
        and "steps must be at most 1,000,000,000" in err
        and not (tmp_path / "run").exists()
    )


def test_ctrl_c_stops_a_sweep_with_one_line_and_code_130(tmp_path):
    command = [
        sys.executable,
        "-m",
        "erl_lite",
        "run",
        "td3",
        "Pendulum-v1",
        "--seeds",
        "0-1",
        "--steps",
        "20000",
        "--out",
        str(tmp_path),
        "--jobs",
        "2",
    ]
    sweep = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob("*/curve.csv")):
        time.sleep(0.5)
    time.sleep(2)
    sweep.send_signal(signal.SIGINT)
    _, err = sweep.communicate(timeout=120)
    assert sweep.returncode == 130, err
    assert "Traceback" not in err, err
    assert (
        "interrupted: every run keeps its last checkpoint; run the same command again "
        "to resume"
        in err.splitlines()
    ), err
