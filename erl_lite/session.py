"""What every training loop shares: the evaluation schedule and learning curve, the progress
bar, checkpoints, the random states, and the check for non-finite losses."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from .rollout import evaluate_episodes
from .rundir import CURVE_COLUMNS, LEGACY_CURVE_COLUMNS, RunDirectory

LOSS_LOG_EVERY = 1_000  # environment steps between two TensorBoard loss records


@dataclass
class EvalConfig:
    """The evaluation schedule (ALGORITHMS.md, evaluation protocol).

    Attributes
    ----------
    eval_every : int, default 5,000
        Environment steps between evaluations (one also at step 0 and one at the end).
    eval_episodes : int, default 10
        Deterministic episodes per evaluation.
    """

    eval_every: int = 5_000
    eval_episodes: int = 10


class NonFiniteLossError(RuntimeError):
    """A loss became NaN or infinite; the run stopped at ``step`` and its last checkpoint is kept."""

    def __init__(self, message: str, step: int):
        super().__init__(message)
        self.step = step


class Recorder:
    """The evaluation schedule, the learning curve, the progress bar and the checkpoints of a run.

    Shared by every algorithm's loop; the loop decides *when* a checkpoint is safe (an
    episode or generation boundary) and what goes in it.
    """

    def __init__(self, config: dict, eval_config: EvalConfig, eval_env: gym.Env, run_dir: RunDirectory | None, progress: bool):
        self.config = config
        self.eval_config = eval_config
        self.eval_env = eval_env
        self.run_dir = run_dir
        self.rows: list[dict] = []
        self.wall_time = 0.0
        self._started = time.perf_counter()
        self.checkpoint_pending = False
        self.eval_seed = 2**20 + 1000 * config["seed"]  # the same start states at every evaluation
        self.writer = None  # a TensorBoard SummaryWriter, when asked for
        self.count_updates: Callable[[], int] = lambda: 0  # the agent's gradient updates so far (set by train)
        self._last_loss_log: dict[str, int] = {}
        self.bar = tqdm(total=config["steps"], unit="step", disable=not progress, dynamic_ncols=True, desc=f"{config['algo']} {config['env']}")

    @property
    def next_eval(self) -> int:
        """Step of the next scheduled evaluation: 0, eval_every, 2 eval_every, ..."""
        return len(self.rows) * self.eval_config.eval_every

    def elapsed(self) -> float:
        return self.wall_time + time.perf_counter() - self._started

    def evaluate(self, step: int, act: Callable[[np.ndarray], np.ndarray]) -> dict:
        """Evaluate ``act`` (deterministic, in [-1, 1]) and append a row to the curve: the
        return's mean and SD, the mean episode length and the gradient updates made so far."""
        returns, lengths = evaluate_episodes(act, self.eval_env, self.eval_config.eval_episodes, self.eval_seed)
        row = {
            "steps": int(step), "return_mean": float(returns.mean()), "return_std": float(returns.std()),
            "length_mean": float(lengths.mean()), "updates": int(self.count_updates()), "wall_time": round(self.elapsed(), 3),
        }
        self.rows.append(row)
        if self.run_dir is not None:
            self.run_dir.append_curve_row(row)
        self.checkpoint_pending = True
        self.bar.set_postfix_str(f"eval {row['return_mean']:.1f} ± {row['return_std']:.1f}")
        if self.writer is not None:
            self.writer.add_scalar("eval/return_mean", row["return_mean"], step)
            self.writer.add_scalar("eval/return_std", row["return_std"], step)
            self.writer.add_scalar("time/steps_per_second", step / max(row["wall_time"], 1e-9), step)
            self.writer.flush()
        return row

    def open_tensorboard(self, log_dir, step: int) -> None:
        """Write TensorBoard events to ``log_dir``; events after ``step`` (a resumed run) are purged."""
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:
            raise ValueError("tensorboard=True needs the tensorboard package: pip install tensorboard==2.21.0") from None
        self.writer = SummaryWriter(str(log_dir), purge_step=step if step > 0 else None)

    def log_losses(self, losses: dict[str, torch.Tensor], step: int) -> None:
        """Losses to TensorBoard, at most once every LOSS_LOG_EVERY environment steps."""
        if self.writer is None:
            return
        for name, value in losses.items():  # each loss on its own clock (TD3's actor learns every other update)
            if step - self._last_loss_log.get(name, -LOSS_LOG_EVERY) >= LOSS_LOG_EVERY:
                self._last_loss_log[name] = step
                self.writer.add_scalar(f"loss/{name}", float(value), step)

    def maybe_evaluate(self, step: int, act: Callable[[np.ndarray], np.ndarray]) -> None:
        """Evaluate if ``step`` has reached the next scheduled evaluation."""
        if step >= self.next_eval:
            self.evaluate(step, act)

    def finish_curve(self, step: int, act: Callable[[np.ndarray], np.ndarray]) -> None:
        """The final evaluation at the end of the budget (unless one was just made there)."""
        if not self.rows or self.rows[-1]["steps"] < step:
            self.evaluate(step, act)

    def progress(self, step: int) -> None:
        self.bar.update(step - self.bar.n)

    def state(self) -> dict:
        return {"curve_rows": [[r[c] for c in CURVE_COLUMNS] for r in self.rows], "wall_time": self.elapsed()}

    def load_state(self, state: dict) -> None:
        columns = {len(CURVE_COLUMNS): CURVE_COLUMNS, len(LEGACY_CURVE_COLUMNS): LEGACY_CURVE_COLUMNS}
        self.rows = [{c: float("nan") for c in CURVE_COLUMNS} | dict(zip(columns[len(r)], r, strict=True)) for r in state["curve_rows"]]
        self.wall_time = state["wall_time"]
        self._started = time.perf_counter()
        if self.run_dir is not None:
            self.run_dir.truncate_curve(self.rows)

    def save_checkpoint(self, state: dict) -> None:
        if self.run_dir is not None:
            self.run_dir.save_checkpoint({"algo": self.config["algo"], "config": self.config, "recorder": self.state(), **state})
        self.checkpoint_pending = False

    def curve(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=CURVE_COLUMNS)

    def close(self) -> None:
        self.bar.close()
        if self.writer is not None:
            self.writer.close()


def derive_seeds(seed: int, n: int) -> list[int]:
    """``n`` independent seeds from one (so that the streams of a run do not repeat each other)."""
    return [int(s) for s in np.random.SeedSequence(seed).generate_state(n)]


def rng_states(loop_rng: np.random.Generator) -> dict:
    return {"torch": torch.get_rng_state(), "numpy": loop_rng.bit_generator.state}


def set_rng_states(state: dict, loop_rng: np.random.Generator) -> None:
    torch.set_rng_state(state["torch"])
    loop_rng.bit_generator.state = state["numpy"]


def check_finite(losses: dict[str, torch.Tensor], step: int, recorder: Recorder) -> None:
    """Stop the run with NonFiniteLossError if a loss is NaN or infinite (and log the losses)."""
    recorder.log_losses(losses, step)
    for name, value in losses.items():
        if not torch.isfinite(value):
            where = f"; the last good checkpoint is kept in {recorder.run_dir.path}" if recorder.run_dir else ""
            raise NonFiniteLossError(
                f"{name} became {float(value)} at environment step {step}; the run stopped{where}. "
                "Check the rewards and observations of the env, or lower the learning rates.",
                step,
            )


def episode_seed(loop_rng: np.random.Generator) -> int:
    return int(loop_rng.integers(2**31))


@dataclass
class Context:
    """What a training loop works with."""

    env: gym.Env  # the training env (actions in [-1, 1])
    new_env: Callable[[], gym.Env]  # another env of the same task (to run a population side by side)
    cfg: Any  # the agent's hyperparameters
    recorder: Recorder
    steps: int  # the budget
    rng: np.random.Generator  # the loop's random stream (env seeds, random actions)
    resume: dict | None  # the checkpoint to continue from
