"""What every off-policy agent shares: the hyperparameters of the training loop and a
small interface (act, update, state_dict, load_state_dict)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch


@dataclass
class OffPolicyConfig:
    """Hyperparameters of the off-policy training loop (the same names for every agent).

    Attributes
    ----------
    hidden_sizes : tuple of int
        Widths of the hidden layers of the actor and of each critic.
    actor_lr, critic_lr : float
        Adam learning rates.
    gamma : float
        Discount factor.
    tau : float
        Polyak rate of the target networks: target <- (1 - tau) target + tau online.
    batch_size : int
        Transitions per mini-batch.
    buffer_size : int
        Capacity of the replay buffer.
    start_steps : int or None
        Environment steps of uniformly random actions before the policy acts and the
        updates start. ``None``: the task's value from ``erl_lite.TASKS`` (small tasks with
        small budgets), otherwise the algorithm's paper default.
    updates_per_step : int
        Gradient updates after each environment step.
    """

    hidden_sizes: tuple[int, ...] = (256, 256)
    actor_lr: float = 3e-4
    critic_lr: float = 3e-4
    gamma: float = 0.99
    tau: float = 0.005
    batch_size: int = 256
    buffer_size: int = 1_000_000
    start_steps: int | None = None
    updates_per_step: int = 1

    #: the warm-up used when neither the caller nor the task table sets one
    paper_start_steps = 10_000


def to_tensor(obs: np.ndarray) -> torch.Tensor:
    """A float32 tensor (a batch of one for a single observation)."""
    return torch.as_tensor(obs, dtype=torch.float32)


class CheckpointMixin:
    """``state_dict`` / ``load_state_dict`` over the modules and optimisers named in ``state_parts``,
    plus the update counter and, where the agent has one, its NumPy RNG."""

    state_parts: tuple[str, ...] = ()

    def state_dict(self) -> dict:
        state = {name: getattr(self, name).state_dict() for name in self.state_parts}
        state["num_updates"] = self.num_updates
        if hasattr(self, "rng"):
            state["rng"] = self.rng.bit_generator.state
        return state

    def load_state_dict(self, state: dict) -> None:
        for name in self.state_parts:
            getattr(self, name).load_state_dict(state[name])
        self.num_updates = state["num_updates"]
        if hasattr(self, "rng"):
            self.rng.bit_generator.state = state["rng"]
