"""erl_lite: the library of the book *Evolutionary Reinforcement Learning for Continuous
Control*.

    import erl_lite as erl
    run = erl.train("td3", "Pendulum-v1", steps=15_000, seed=0)
    run.curve            # steps, return_mean, return_std, wall_time
    erl.evaluate(run.policy, "Pendulum-v1", episodes=10, seed=100)
    erl.sweep("td3,sac", "Hopper-v5", seeds="0-9", steps=1_000_000,
              out="runs/hopper", jobs=4)
    print(erl.compare("runs/hopper").to_markdown())
"""

from __future__ import annotations

import os
from pathlib import Path

# no screen: MuJoCo renders off-screen through EGL (before mujoco is imported)
if "DISPLAY" not in os.environ:
    os.environ.setdefault("MUJOCO_GL", "egl")

from .algorithms.agents.ddpg import DDPG, DDPGConfig
from .algorithms.agents.reinforce import Reinforce, ReinforceConfig
from .algorithms.agents.sac import SAC, SACConfig
from .algorithms.agents.td3 import TD3, TD3Config
from .algorithms.buffer import Batch, ReplayBuffer
from .algorithms.hybrids.cem import SepCEM
from .algorithms.nets import (
    Critics,
    DeterministicActor,
    GaussianActor,
    get_flat_params,
    polyak_update,
    set_flat_params,
)
from .algorithms.table import ALGORITHMS
from .analysis import aggregate, reliability
from .analysis.hyperparameter_table import hyperparameters
from .analysis.plots import (
    curves_over_seeds,
    method_colors,
    panel_grid,
    plot_learning_curves,
)
from .analysis.stats import Comparison, compare, load_results
from .experiments.configuration import RunConfig, valid_overrides
from .experiments.sweeps import Outcome, parse_seeds, sweep
from .experiments.training import Policy, Run, load, torch_threads, train
from .running.envs import TASKS, MuJoCoWarning, Task, make_env
from .running.rollout import evaluate, run_episode
from .running.rundir import CheckpointError, RunLockedError, RunWriteError
from .running.session import (
    EvalConfig,
    NonFiniteEnvError,
    NonFiniteError,
    NonFiniteLossError,
    evaluation_seed,
)
from .running.video import render_episode, save_video
from .source import show_source, source_text

SCALES = ("smoke", "book", "paper")


def scale() -> str:
    """The experiment scale: ``ERL_LITE_SCALE`` = smoke | book (default) | paper."""
    value = os.environ.get("ERL_LITE_SCALE", "book").strip().lower() or "book"
    if value not in SCALES:
        raise ValueError(
            f"ERL_LITE_SCALE must be one of {', '.join(SCALES)}; got {value!r}"
        )
    return value


BOOK_RUNS = Path("results") / "book-scale"
"""The committed runs of the book's chapters at the book scale, below the repository."""


def book_runs(root: str | Path = "..") -> Path:
    """The folder of the chapters' runs at the current scale, below the repository
    ``root`` (the chapters run in ``book/``, so ``..``).

    At the ``book`` scale it is the committed ``results/book-scale/``: the chapters find
    their runs there, made by the same calls, and load them instead of training, so the
    build takes minutes. With ``ERL_LITE_RETRAIN=1``, and at the other scales, it is
    ``runs/book-SCALE/``, where the chapters train them (again).
    """
    current = scale()
    retrain = os.environ.get("ERL_LITE_RETRAIN", "").strip()
    if retrain not in ("", "0", "1"):
        raise ValueError(f"ERL_LITE_RETRAIN must be 0 or 1; got {retrain!r}")
    if current == "book" and retrain != "1":
        return Path(root) / BOOK_RUNS
    return Path(root) / "runs" / f"book-{current}"


__all__ = [
    "ALGORITHMS", "BOOK_RUNS", "book_runs", "RunConfig", "aggregate", "reliability",
    "Batch", "CheckpointError",
    "RunWriteError", "Comparison", "Outcome",
    "RunLockedError", "compare", "load", "load_results", "render_episode", "save_video",
    "parse_seeds", "sweep", "DDPG", "DDPGConfig", "DeterministicActor", "EvalConfig",
    "GaussianActor", "NonFiniteEnvError", "NonFiniteError", "NonFiniteLossError",
    "Policy", "Reinforce", "ReinforceConfig", "ReplayBuffer", "Run", "SAC", "SACConfig",
    "SCALES", "SepCEM", "TASKS", "TD3", "TD3Config", "Task", "Critics", "evaluate",
    "evaluation_seed",
    "get_flat_params", "make_env", "MuJoCoWarning", "plot_learning_curves",
    "curves_over_seeds", "method_colors", "panel_grid", "polyak_update", "run_episode",
    "scale",
    "set_flat_params",
    "hyperparameters", "show_source", "source_text", "torch_threads", "train",
    "valid_overrides",
]
