"""train(algo, env, steps=..., seed=...) -> Run: budget, evaluation schedule, progress, checkpoints.

Every environment step of training counts against ``steps``, the random warm-up included.
Evaluations (``eval_episodes`` deterministic episodes every ``eval_every`` steps, on a
separate env) are neither counted nor stored in the replay buffer.

A run with ``out`` writes its run directory (see ``rundir.py``) and resumes from it:
checkpoints are taken at the first episode boundary after each evaluation and hold the
networks, optimisers, replay buffer, counters and every random state, so that a resumed
run continues exactly as the uninterrupted one would have.
"""

from __future__ import annotations

import dataclasses
import math
import time
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd
import torch
from tqdm.auto import tqdm

from .agents.ddpg import DDPG, DDPGConfig
from .agents.reinforce import Reinforce, ReinforceConfig
from .agents.sac import SAC, SACConfig
from .agents.td3 import TD3, TD3Config
from .buffer import ReplayBuffer
from .envs import TASKS, EnvSpec, env_name, make_env, to_env_action
from .rollout import evaluate_episodes
from .rundir import CURVE_COLUMNS, POLICY_FORMAT, RunDirectory, load_trusted, to_json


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


@dataclass(frozen=True)
class Algorithm:
    """An entry of the algorithm table: the agent, its hyperparameters and its training loop."""

    agent: type
    config: type
    loop: Callable


ALGORITHMS: dict[str, Algorithm] = {}


class NonFiniteLossError(RuntimeError):
    """A loss became NaN or infinite; the run stopped at ``step`` and its last checkpoint is kept."""

    def __init__(self, message: str, step: int):
        super().__init__(message)
        self.step = step


class Policy:
    """A trained policy: observation -> action in the env's own action space (deterministic).

    ``normalized(obs)`` gives the action in [-1, 1], as the agent sees it.
    """

    def __init__(self, act: Callable[[np.ndarray], np.ndarray], action_space: gym.spaces.Box):
        self.normalized = act
        self.action_space = action_space

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return to_env_action(self.normalized(obs), self.action_space).astype(self.action_space.dtype)


@dataclass
class Run:
    """The result of ``train``.

    Attributes
    ----------
    curve : pandas.DataFrame
        One row per evaluation: steps, return_mean, return_std, wall_time (seconds of training).
    policy : Policy
        Observation -> action in the env's own action space.
    config : dict
        Every hyperparameter actually used (JSON-serialisable).
    agent : object
        The trained agent (its networks, for chapters that look inside).
    out : pathlib.Path or None
        The run directory, if any.
    extras : dict
        Algorithm-specific records (e.g. the hybrids' per-generation table).
    """

    curve: pd.DataFrame
    policy: Policy
    config: dict
    agent: Any
    out: Path | None = None
    extras: dict = field(default_factory=dict)


# -- configuration ------------------------------------------------------------------------


def config_fields(config_cls: type) -> dict[str, Any]:
    """The hyperparameter names of a config dataclass with their type annotations."""
    hints = typing.get_type_hints(config_cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(config_cls)}


def valid_overrides(algo: str) -> list[str]:
    """Every keyword ``train`` accepts for ``algo``."""
    return [*config_fields(ALGORITHMS[algo].config), *config_fields(EvalConfig)]


def coerce(name: str, value: Any, annotation: Any) -> Any:
    """Check ``value`` against the field's annotation; lists become tuples. Raises ValueError."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if value is None and type(None) in args:
        return None
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        annotation = next(a for a in args if a is not type(None))
        origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    try:
        if origin is tuple:
            if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
                raise TypeError
            items = tuple(value)
            if not items or any(isinstance(v, bool) or not float(v).is_integer() or v <= 0 for v in items):
                raise TypeError
            return tuple(int(v) for v in items)
        if annotation is bool:
            if not isinstance(value, (bool, np.bool_)):
                raise TypeError
            return bool(value)
        if annotation is int:
            if isinstance(value, bool) or not float(value).is_integer():
                raise TypeError
            return int(value)
        if annotation is float:
            if isinstance(value, bool):
                raise TypeError
            return float(value)
        if annotation is str:
            if not isinstance(value, str):
                raise TypeError
            return value
    except (TypeError, ValueError):
        pass
    else:
        return value
    kind = "a sequence of positive integers" if origin is tuple else getattr(annotation, "__name__", str(annotation))
    raise ValueError(f"{name} must be {kind}, got {value!r}")


def build_configs(algo: str, env: EnvSpec, steps: int, seed: int, overrides: dict) -> tuple[Any, EvalConfig, dict]:
    """Validate the arguments of ``train`` and resolve every hyperparameter.

    Returns the agent's config, the evaluation config and the JSON-ready record of both.
    """
    if algo not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algo!r}; valid: {', '.join(ALGORITHMS)}")
    if isinstance(steps, bool) or not isinstance(steps, (int, np.integer)) or steps <= 0:
        raise ValueError(f"steps must be a positive integer (the environment-step budget), got {steps!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    spec = ALGORITHMS[algo]
    agent_fields, eval_fields = config_fields(spec.config), config_fields(EvalConfig)
    unknown = sorted(set(overrides) - set(agent_fields) - set(eval_fields))
    if unknown:
        raise ValueError(
            f"unknown hyperparameter{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
            f"for {algo}; valid: {', '.join(valid_overrides(algo))}"
        )
    agent_kwargs = {k: coerce(k, v, agent_fields[k]) for k, v in overrides.items() if k in agent_fields}
    eval_kwargs = {k: coerce(k, v, eval_fields[k]) for k, v in overrides.items() if k in eval_fields}
    for name, value in {**agent_kwargs, **eval_kwargs}.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool) and name not in SIGNED:
            if not math.isfinite(value) or value < 0 or (value == 0 and name not in ZERO_ALLOWED):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
    if "start_steps" in agent_fields and agent_kwargs.get("start_steps") is None:
        task = TASKS.get(env) if isinstance(env, str) else None
        agent_kwargs["start_steps"] = (
            task.start_steps if task is not None and task.start_steps is not None else spec.config.paper_start_steps
        )
    try:
        agent_config = spec.config(**agent_kwargs)
    except ValueError as err:
        raise ValueError(f"{algo}: {err}") from None
    eval_config = EvalConfig(**eval_kwargs)
    record = {
        "algo": algo,
        "env": env_name(env),
        "steps": int(steps),
        "seed": int(seed),
        **dataclasses.asdict(agent_config),
        **dataclasses.asdict(eval_config),
    }
    return agent_config, eval_config, to_json(record)


#: hyperparameters for which 0 is meaningful, and those that may be negative
ZERO_ALLOWED = {"start_steps", "gamma", "tau", "exploration_noise", "policy_noise", "noise_clip", "alpha"}
SIGNED = {"target_entropy", "initial_log_std"}


# -- what every training loop shares ------------------------------------------------------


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
        self.bar = tqdm(total=config["steps"], unit="step", disable=not progress, dynamic_ncols=True, desc=f"{config['algo']} {config['env']}")

    @property
    def next_eval(self) -> int:
        """Step of the next scheduled evaluation: 0, eval_every, 2 eval_every, ..."""
        return len(self.rows) * self.eval_config.eval_every

    def elapsed(self) -> float:
        return self.wall_time + time.perf_counter() - self._started

    def evaluate(self, step: int, act: Callable[[np.ndarray], np.ndarray]) -> dict:
        """Evaluate ``act`` (deterministic, in [-1, 1]) and append a row to the curve."""
        returns = evaluate_episodes(act, self.eval_env, self.eval_config.eval_episodes, self.eval_seed)
        row = {"steps": int(step), "return_mean": float(returns.mean()), "return_std": float(returns.std()), "wall_time": round(self.elapsed(), 3)}
        self.rows.append(row)
        if self.run_dir is not None:
            self.run_dir.append_curve_row(row)
        self.checkpoint_pending = True
        self.bar.set_postfix_str(f"eval {row['return_mean']:.1f} ± {row['return_std']:.1f}")
        return row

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
        return {"curve_rows": [list(r.values()) for r in self.rows], "wall_time": self.elapsed()}

    def load_state(self, state: dict) -> None:
        self.rows = [dict(zip(CURVE_COLUMNS, r, strict=True)) for r in state["curve_rows"]]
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


def rng_states(loop_rng: np.random.Generator) -> dict:
    return {"torch": torch.get_rng_state(), "numpy": loop_rng.bit_generator.state}


def set_rng_states(state: dict, loop_rng: np.random.Generator) -> None:
    torch.set_rng_state(state["torch"])
    loop_rng.bit_generator.state = state["numpy"]


def check_finite(losses: dict[str, torch.Tensor], step: int, recorder: Recorder) -> None:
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


# -- the training loops -------------------------------------------------------------------


def off_policy_loop(agent, env: gym.Env, cfg, recorder: Recorder, steps: int, loop_rng: np.random.Generator, resume: dict | None) -> None:
    """The loop of DDPG, TD3 and SAC (thesis Algorithm 1, CEC Algorithm 1):

        for t = 1 .. steps:
            a = uniform(-1, 1) if t <= start_steps else agent.act(s)   (exploration)
            s', r, terminated, truncated = env.step(a); D <- D + (s, a, r, s', terminated)
            if t > start_steps: updates_per_step times: agent.update(sample of D)
            evaluate every eval_every steps (not counted, not buffered)
    """
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    buffer = ReplayBuffer(obs_dim, act_dim, capacity=min(cfg.buffer_size, steps), seed=int(loop_rng.integers(2**31)))
    step = 0
    if resume is not None:
        agent.load_state_dict(resume["agent"])
        buffer.load_state_dict(resume["buffer"])
        set_rng_states(resume["rng"], loop_rng)
        step = resume["step"]

    def act_deterministic(o):
        return agent.act(o, explore=False)

    def checkpoint():
        recorder.save_checkpoint({"step": step, "agent": agent.state_dict(), "buffer": buffer.state_dict(), "rng": rng_states(loop_rng)})

    if step == 0:
        recorder.maybe_evaluate(step, act_deterministic)
    obs, _ = env.reset(seed=episode_seed(loop_rng))
    while step < steps:
        if step < cfg.start_steps:
            action = loop_rng.uniform(-1.0, 1.0, size=act_dim).astype(np.float32)
        else:
            action = agent.act(obs, explore=True)
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add(obs, action, reward, next_obs, terminated)
        obs = next_obs
        step += 1
        if step > cfg.start_steps:
            for _ in range(cfg.updates_per_step):
                check_finite(agent.update(buffer.sample(cfg.batch_size)), step, recorder)
        recorder.maybe_evaluate(step, act_deterministic)
        if terminated or truncated:
            recorder.progress(step)
            if recorder.checkpoint_pending and step < steps:
                checkpoint()
            obs, _ = env.reset(seed=episode_seed(loop_rng))
    recorder.finish_curve(step, act_deterministic)
    recorder.progress(step)
    checkpoint()


def on_policy_loop(agent, env: gym.Env, cfg, recorder: Recorder, steps: int, loop_rng: np.random.Generator, resume: dict | None) -> None:
    """The loop of REINFORCE: collect whole episodes until a batch of ``batch_size`` steps,
    update, discard the batch. An episode cut by the end of the budget counts as truncated."""
    step = 0
    if resume is not None:
        agent.load_state_dict(resume["agent"])
        set_rng_states(resume["rng"], loop_rng)
        step = resume["step"]

    def act_deterministic(o):
        return agent.act(o, explore=False)

    if step == 0:
        recorder.maybe_evaluate(step, act_deterministic)
    while step < steps:
        episodes, batch_steps = [], 0
        while batch_steps < cfg.batch_size and step < steps:
            obs, _ = env.reset(seed=episode_seed(loop_rng))
            observations, actions, rewards = [], [], []
            terminated = truncated = False
            while not (terminated or truncated) and step < steps:
                action = agent.act(obs, explore=True)
                next_obs, reward, terminated, truncated, _ = env.step(np.clip(action, -1.0, 1.0))
                observations.append(obs)
                actions.append(action)
                rewards.append(reward)
                obs = next_obs
                step += 1
                recorder.maybe_evaluate(step, act_deterministic)
            bootstrap = 0.0 if terminated else agent.state_value(obs)
            episodes.append({"obs": np.array(observations), "action": np.array(actions), "reward": np.array(rewards), "bootstrap": bootstrap})
            batch_steps += len(rewards)
            recorder.progress(step)
        check_finite(agent.update(episodes), step, recorder)
        if recorder.checkpoint_pending and step < steps:
            recorder.save_checkpoint({"step": step, "agent": agent.state_dict(), "rng": rng_states(loop_rng)})
    recorder.finish_curve(step, act_deterministic)
    recorder.save_checkpoint({"step": step, "agent": agent.state_dict(), "rng": rng_states(loop_rng)})


ALGORITHMS.update(
    {
        "reinforce": Algorithm(Reinforce, ReinforceConfig, on_policy_loop),
        "ddpg": Algorithm(DDPG, DDPGConfig, off_policy_loop),
        "td3": Algorithm(TD3, TD3Config, off_policy_loop),
        "sac": Algorithm(SAC, SACConfig, off_policy_loop),
    }
)


# -- the public entry point -----------------------------------------------------------------


def make_agent(algo: str, agent_config, env: gym.Env, seed: int):
    """A fresh agent of ``algo`` for ``env`` (network initialisation draws from torch's RNG)."""
    obs_dim, act_dim = env.observation_space.shape[0], env.action_space.shape[0]
    return ALGORITHMS[algo].agent(obs_dim, act_dim, agent_config, seed=seed)


def train(algo: str, env: EnvSpec, steps: int, seed: int = 0, out: str | Path | None = None, progress: bool = True, **overrides) -> Run:
    """Train ``algo`` on ``env`` for a budget of ``steps`` environment steps.

    Parameters
    ----------
    algo : str
        One of ``erl_lite.ALGORITHMS``: "reinforce", "ddpg", "td3", "sac", ...
    env : str or callable
        A Gymnasium id or a callable returning a Gymnasium env with a bounded Box action space.
    steps : int
        The budget: every environment step of training counts, the random warm-up included.
    seed : int
        Seeds torch, the action noise, the replay sampling and the env resets: the same seed
        gives the same curve on the same machine.
    out : path, optional
        A run directory: config.json, curve.csv, checkpoint.pt, policy.pt, done. An interrupted
        run resumes from its last checkpoint; a finished run is loaded, not retrained.
    progress : bool
        Show a tqdm progress bar (steps/s and the last evaluation).
    **overrides
        Hyperparameters (see ``valid_overrides(algo)`` and each agent's config docstring),
        e.g. ``batch_size=128, eval_every=1000``.

    Returns
    -------
    Run

    Raises
    ------
    ValueError
        For an unknown algorithm, env id or hyperparameter, a non-positive budget, an env
        without a bounded Box action space, or an ``out`` that holds another run. Nothing is
        written to disk then.
    NonFiniteLossError
        If a loss becomes NaN or infinite (the last good checkpoint is kept).
    CheckpointError
        For a corrupt or foreign checkpoint in ``out``.
    """
    agent_config, eval_config, config = build_configs(algo, env, steps, seed, overrides)
    train_env = make_env(env)
    eval_env = make_env(env)
    run_dir = RunDirectory(out) if out is not None else None
    try:
        if run_dir is not None:
            run_dir.check_config(config)
            if run_dir.is_done() and run_dir.policy_path.exists():
                return load_run(run_dir, config, train_env)
            resume = run_dir.load_checkpoint(algo) if run_dir.has_checkpoint() else None
            run_dir.create(config)
        else:
            resume = None

        torch.manual_seed(seed)
        loop_rng = np.random.default_rng(seed)
        agent = make_agent(algo, agent_config, train_env, seed)
        recorder = Recorder(config, eval_config, eval_env, run_dir, progress)
        if resume is not None:
            recorder.load_state(resume["recorder"])
            recorder.progress(resume["step"])
        try:
            ALGORITHMS[algo].loop(agent, train_env, agent_config, recorder, steps, loop_rng, resume)
        finally:
            recorder.close()
        if run_dir is not None:
            run_dir.save_policy({"algo": algo, "config": config, "actor": agent.actor.state_dict()})
            run_dir.mark_done()
        policy = Policy(lambda o: agent.act(o, explore=False), train_env.original_action_space)
        return Run(recorder.curve(), policy, config, agent, run_dir.path if run_dir else None)
    finally:
        eval_env.close()


def load_run(run_dir: RunDirectory, config: dict, env: gym.Env) -> Run:
    """A finished run read back from its directory: curve, config and final policy."""
    state = load_trusted(run_dir.policy_path, POLICY_FORMAT)
    agent_config, _, _ = build_configs(config["algo"], config["env"], config["steps"], config["seed"], {k: v for k, v in config.items() if k not in ("algo", "env", "steps", "seed")})
    agent = make_agent(config["algo"], agent_config, env, config["seed"])
    agent.actor.load_state_dict(state["actor"])
    policy = Policy(lambda o: agent.act(o, explore=False), env.original_action_space)
    return Run(run_dir.read_curve(), policy, config, agent, run_dir.path)
