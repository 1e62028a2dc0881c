"""The run directory: config.json, curve.csv, checkpoint.pt, policy.pt and done.

Written so that nothing is ever lost or silently overwritten: the curve is appended and
flushed at every evaluation, checkpoints are written to a temporary file and renamed, a
directory that holds another run's config is refused, and checkpoints load with
``weights_only=True``.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
from pathlib import Path

import pandas as pd
import torch

CHECKPOINT_FORMAT = "erl_lite-checkpoint-v1"
POLICY_FORMAT = "erl_lite-policy-v1"
CURVE_COLUMNS = ["steps", "return_mean", "return_std", "length_mean", "updates", "wall_time"]
#: the columns of curve.csv before episode lengths and update counts were recorded
LEGACY_CURVE_COLUMNS = ["steps", "return_mean", "return_std", "wall_time"]
#: hyperparameters added later, with the value that reproduces what a run made before them did
LEGACY_CONFIG_VALUES = {"raise_after_warmup": False}


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be read, or that belongs to another run."""


class RunLockedError(RuntimeError):
    """Another process is training into the same run directory."""


def to_json(config: dict) -> dict:
    """``config`` as it reads back from JSON (tuples become lists)."""
    return json.loads(json.dumps(config))


class RunDirectory:
    """The files of one run under ``path``."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.config_path = self.path / "config.json"
        self.curve_path = self.path / "curve.csv"
        self.checkpoint_path = self.path / "checkpoint.pt"
        self.policy_path = self.path / "policy.pt"
        self.done_path = self.path / "done"
        self.lock_path = self.path / "lock"
        self._lock_file = None

    # -- state of the directory ---------------------------------------------------------
    def is_done(self) -> bool:
        return self.done_path.exists()

    def has_checkpoint(self) -> bool:
        return self.checkpoint_path.exists()

    def check_config(self, config: dict) -> None:
        """Refuse a directory that holds a run with another configuration."""
        if self.path.exists() and not self.path.is_dir():
            raise ValueError(f"--out {self.path} exists and is not a directory")
        if not self.config_path.exists():
            if self.path.exists() and any(p.name != "lock" for p in self.path.iterdir()):
                raise ValueError(
                    f"{self.path} is not empty and holds no config.json: it is not a run directory; "
                    "choose another output directory"
                )
            return
        try:
            saved = json.loads(self.config_path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"{self.config_path} is not valid JSON ({err}); choose another output directory") from err
        wanted = to_json(config)
        saved = with_legacy_values(saved, wanted)
        if saved != wanted:
            keys = sorted(set(saved) | set(wanted))
            diff = [f"{k}: saved {saved.get(k)!r}, asked {wanted.get(k)!r}" for k in keys if saved.get(k) != wanted.get(k)]
            raise ValueError(
                f"{self.path} holds another run ({'; '.join(diff)}); a run directory is never "
                "overwritten: choose another output directory, or delete this one"
            )

    def lock(self) -> None:
        """Hold the directory for this process (released when it ends, even by SIGKILL)."""
        self.path.mkdir(parents=True, exist_ok=True)
        handle = open(self.lock_path, "a+")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.seek(0)
            owner = handle.read().strip() or "unknown"
            handle.close()
            raise RunLockedError(f"{self.path} is being trained by another process (pid {owner}); wait for it, or stop it first") from None
        handle.seek(0)
        handle.truncate()
        handle.write(str(os.getpid()))
        handle.flush()
        self._lock_file = handle

    def unlock(self) -> None:
        if self._lock_file is not None:
            fcntl.flock(self._lock_file, fcntl.LOCK_UN)
            self._lock_file.close()
            self._lock_file = None

    def create(self, config: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        if not self.config_path.exists():
            atomic_write_text(self.config_path, json.dumps(to_json(config), indent=2) + "\n")
        if not self.curve_path.exists():
            atomic_write_text(self.curve_path, ",".join(CURVE_COLUMNS) + "\n")

    def start_fresh(self) -> None:
        """A run that starts without a checkpoint: rows an earlier attempt wrote before its first
        checkpoint are void (that attempt is lost), so the records restart empty."""
        self.truncate_curve([])
        (self.path / "generations.csv").unlink(missing_ok=True)

    # -- the learning curve -------------------------------------------------------------
    def append_curve_row(self, row: dict) -> None:
        with open(self.curve_path, "a", newline="") as f:
            csv.writer(f).writerow([row[c] for c in CURVE_COLUMNS])
            f.flush()
            os.fsync(f.fileno())

    def truncate_curve(self, rows: list[dict]) -> None:
        """Rewrite the curve as the checkpoint knows it (drop rows written after the checkpoint)."""
        lines = [",".join(CURVE_COLUMNS)] + [",".join(repr(r[c]) for c in CURVE_COLUMNS) for r in rows]
        atomic_write_text(self.curve_path, "\n".join(lines) + "\n")

    def read_curve(self) -> pd.DataFrame:
        """The curve, with the columns of CURVE_COLUMNS (NaN where an older run did not record one)."""
        return read_curve_file(self.curve_path)

    # -- checkpoints ----------------------------------------------------------------------
    def save_checkpoint(self, state: dict) -> None:
        atomic_torch_save({"format": CHECKPOINT_FORMAT, **state}, self.checkpoint_path)

    def load_checkpoint(self, algo: str) -> dict:
        state = load_trusted(self.checkpoint_path, CHECKPOINT_FORMAT)
        if state.get("algo") != algo:
            raise CheckpointError(
                f"{self.checkpoint_path} is a checkpoint of {state.get('algo')!r}, not of {algo!r}"
            )
        return state

    def save_policy(self, state: dict) -> None:
        atomic_torch_save({"format": POLICY_FORMAT, **state}, self.policy_path)

    def mark_done(self) -> None:
        atomic_write_text(self.done_path, "")


def with_legacy_values(saved: dict, wanted: dict) -> dict:
    """``saved`` with the hyperparameters it predates filled in as the run had them."""
    missing = {k: v for k, v in LEGACY_CONFIG_VALUES.items() if k in wanted and k not in saved}
    return {**saved, **missing}


def read_curve_file(path: Path) -> pd.DataFrame:
    """A curve.csv, new or old, with the columns of CURVE_COLUMNS."""
    curve = pd.read_csv(path)
    return curve.reindex(columns=CURVE_COLUMNS)


def load_trusted(path: Path, expected_format: str) -> dict:
    """torch.load with ``weights_only=True``, with a clear error for a corrupt or foreign file."""
    try:
        state = torch.load(path, weights_only=True, map_location="cpu")
    except Exception as err:  # torch raises several types for a damaged file
        raise CheckpointError(
            f"{path} cannot be read as an erl_lite file ({type(err).__name__}: {str(err)[:200]}); "
            "it is corrupt or was not written by erl_lite. Move it away to start the run afresh."
        ) from err
    if not isinstance(state, dict) or state.get("format") != expected_format:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise CheckpointError(f"{path} is not an {expected_format} file (found format {found!r})")
    return state


def atomic_torch_save(obj, path: Path) -> None:
    tmp = path.with_name(path.name + ".tmp")
    torch.save(obj, tmp)
    os.replace(tmp, path)


def atomic_write_text(path: Path, text: str) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
