"""Episodes: run one, evaluate a policy over several."""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np

from .envs import EnvSpec, make_env

PolicyFn = Callable[[np.ndarray], np.ndarray]


def run_episode(policy: PolicyFn, env: gym.Env, seed: int | None = None) -> tuple[float, int]:
    """Run ``policy`` for one episode (until termination or truncation).

    Returns
    -------
    (float, int)
        The undiscounted return and the number of steps.
    """
    obs, _ = env.reset(seed=seed)
    total, length, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += float(reward)
        length += 1
        done = terminated or truncated
    return total, length


def evaluate_episodes(policy: PolicyFn, env: gym.Env, episodes: int, seed: int) -> np.ndarray:
    """Returns of ``episodes`` episodes, episode k starting from ``reset(seed=seed + k)``."""
    return np.array([run_episode(policy, env, seed=seed + k)[0] for k in range(episodes)])


def evaluate(policy: PolicyFn, env: EnvSpec | gym.Env, episodes: int = 10, seed: int = 0) -> tuple[float, float]:
    """Mean and standard deviation of the undiscounted return of ``policy`` over ``episodes`` episodes.

    Parameters
    ----------
    policy : callable
        Observation -> action in the env's *own* action space (as ``Run.policy``).
    env : str, callable or gymnasium.Env
        A Gymnasium id, a callable returning an env, or an env instance.
    episodes : int
        Number of episodes; episode k is reset with ``seed + k``, so the result is reproducible.
    seed : int
        Seed of the first episode.
    """
    if episodes <= 0:
        raise ValueError(f"episodes must be a positive integer, got {episodes}")
    instance = env if isinstance(env, gym.Env) else make_env(env, rescale=False)
    try:
        returns = evaluate_episodes(policy, instance, episodes, seed)
    finally:
        if instance is not env:
            instance.close()
    return float(returns.mean()), float(returns.std())
