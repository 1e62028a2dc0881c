"""CEM policy search and CEM-RL's CEM-TD3 (Pourchot & Sigaud, 2019).

Thesis 2.4; CEC paper Algorithm 3. The population are actors (flat parameter vectors);
CEM-TD3 adds one shared TD3 critic pair that improves half of them by gradient steps:

    for each generation:
        sample N actors from the CEM distribution
        if more than start_steps steps were made (CEM-TD3 only):
            for the first N/2 actors, one at a time:
                load it into the TD3 actor and target actor, fresh actor optimiser
                (2 actor_steps / N) critic updates, then actor_steps actor updates
                (actor_steps = environment steps of the previous generation; no interaction)
                write the actor back
        evaluate every actor for one episode (no noise): fitness; transitions -> buffer
        refit CEM on the N/2 best
        evaluate the CEM mean mu over 10 episodes (not counted, not buffered)

Plain CEM is the same loop without the gradient phase.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ..agents.td3 import TD3, TD3Config
from ..buffer import ReplayBuffer
from ..cem import SepCEM
from ..nets import DeterministicActor, get_flat_params, polyak_update, set_flat_params
from ..rollout import population_episodes
from ..session import derive_seeds, rng_states, set_rng_states
from .common import GenerationLog, act_with, check_fitness


@dataclass
class CEMParams:
    """Hyperparameters of the CEM distribution (sep-CEM; ALGORITHMS.md).

    Attributes
    ----------
    pop_size : int, default 10
        N, actors per generation.
    sigma_init : float, default 1e-3
        Initial variance of every parameter.
    extra_var, extra_var_limit, extra_var_decay : float, defaults 1e-3, 1e-5, 0.95
        The decaying extra variance eps.
    elitism : bool
        The previous generation's best actor replaces the last sample.
    antithetic : bool, default False
        Antithetic sampling.
    shrink_by_elites : bool, default False
        CEM-RL's code's 1 / N_e factor on the variance (the paper has none).
    parallel_eval : bool, default True
        Evaluate the population side by side (one batched forward over N envs) rather than
        one actor after another; both take the same actions.
    """

    pop_size: int = 10
    sigma_init: float = 1e-3
    extra_var: float = 1e-3
    extra_var_limit: float = 1e-5
    extra_var_decay: float = 0.95
    elitism: bool = False
    antithetic: bool = False
    shrink_by_elites: bool = False
    parallel_eval: bool = True


def make_cem(mean: np.ndarray, cfg: CEMParams, seed: int, pop_size: int | None = None) -> SepCEM:
    return SepCEM(
        mean, sigma_init=cfg.sigma_init, pop_size=pop_size or cfg.pop_size, n_elite=cfg.pop_size // 2,
        extra_var=cfg.extra_var, extra_var_limit=cfg.extra_var_limit, extra_var_decay=cfg.extra_var_decay,
        elitism=cfg.elitism, antithetic=cfg.antithetic, shrink_by_elites=cfg.shrink_by_elites, seed=seed,
    )


@dataclass
class CEMConfig(CEMParams):
    """Hyperparameters of CEM policy search over a deterministic actor (ALGORITHMS.md).

    Attributes
    ----------
    hidden_sizes : tuple of int, default (256, 256)
        The actor whose flattened parameters CEM searches.
    (and those of CEMParams: pop_size, sigma_init, extra_var, extra_var_limit,
    extra_var_decay, elitism, antithetic, shrink_by_elites, parallel_eval)
    """

    hidden_sizes: tuple[int, ...] = (256, 256)


@dataclass
class CEMTD3Config(CEMParams, TD3Config):
    """Hyperparameters of CEM-TD3 (CEM-RL; ALGORITHMS.md).

    CEM-RL's values: batch 100, learning rates 1e-3, 10,000 steps of pure CEM before the
    gradient phase; the CEC paper's (256, 256) networks (CEM-RL used (400, 300)).

    Attributes
    ----------
    start_steps : int or None, default None
        The gradient phase starts once more than start_steps steps were made (None: the
        task's value from erl_lite.TASKS, else 10,000). No random actions: the pure CEM
        generations fill the buffer.
    (and those of TD3Config and CEMParams; exploration_noise and updates_per_step are unused:
    the population is evaluated without noise and trained between generations)
    """

    batch_size: int = 100
    actor_lr: float = 1e-3
    critic_lr: float = 1e-3

    paper_start_steps = 10_000


class CEMRL:
    """A population of actors searched by sep-CEM, with (CEM-TD3) or without (CEM) a TD3 critic.

    ``actor`` holds the CEM mean mu: the policy the curve evaluates and ``Run.policy`` runs.
    """

    def __init__(self, obs_dim: int, act_dim: int, config: CEMConfig | CEMTD3Config, seed: int | None = None):
        self.config = config
        agent_seed, cem_seed = derive_seeds(seed or 0, 2)
        self.td3 = TD3(obs_dim, act_dim, config, seed=agent_seed) if isinstance(config, CEMTD3Config) else None
        self.actor = DeterministicActor(obs_dim, act_dim, config.hidden_sizes)
        if self.td3 is not None:
            self.actor.load_state_dict(self.td3.actor.state_dict())  # mu_0 = the TD3 actor's initialisation
        self.cem = make_cem(get_flat_params(self.actor), config, seed=cem_seed)
        self.num_updates = 0  # critic mini-batch updates of the gradient phases so far

    @torch.no_grad()
    def act(self, obs: np.ndarray, explore: bool = False) -> np.ndarray:
        """The CEM mean's action (CEM explores through its population, not through noise)."""
        return self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy()

    def sync_mean(self) -> None:
        set_flat_params(self.actor, self.cem.mean)

    def state_dict(self) -> dict:
        state = {"cem": self.cem.state_dict(), "actor": self.actor.state_dict(), "num_updates": self.num_updates}
        if self.td3 is not None:
            state["td3"] = self.td3.state_dict()
        return state

    def load_state_dict(self, state: dict) -> None:
        self.cem.load_state_dict(state["cem"])
        self.actor.load_state_dict(state["actor"])
        self.num_updates = state.get("num_updates", 0)
        if self.td3 is not None:
            self.td3.load_state_dict(state["td3"])


def train_half_population(td3: TD3, population: np.ndarray, buffer: ReplayBuffer, actor_steps: int, batch_size: int) -> list[int]:
    """CEM-RL's gradient phase: improve the first N/2 actors of ``population`` in place.

    Returns the actor gradient steps each individual received.
    """
    n_grad = len(population) // 2
    critic_steps = actor_steps // n_grad  # = 2 actor_steps / N
    for i in range(n_grad):
        td3.load_actor(population[i])  # actor and target actor <- theta_i, fresh optimiser
        for _ in range(critic_steps):
            td3.update_critic(buffer.sample(batch_size))
            polyak_update(td3.target_critic, td3.critic, td3.config.tau)
        for _ in range(actor_steps):
            td3.update_actor(buffer.sample(batch_size))
            polyak_update(td3.target_actor, td3.actor, td3.config.tau)
        population[i] = get_flat_params(td3.actor)
    return [actor_steps] * n_grad + [0] * (len(population) - n_grad)


def cem_rl_loop(algo: CEMRL, ctx) -> None:
    """The generation loop of CEM and CEM-TD3 (see the module docstring)."""
    cfg, recorder, steps, rng = ctx.cfg, ctx.recorder, ctx.steps, ctx.rng
    obs_dim, act_dim = ctx.env.observation_space.shape[0], ctx.env.action_space.shape[0]
    envs = [ctx.env] + [ctx.new_env() for _ in range(cfg.pop_size - 1)]
    buffer = ReplayBuffer(obs_dim, act_dim, min(cfg.buffer_size, steps), seed=int(rng.integers(2**31))) if algo.td3 else None
    log = GenerationLog(recorder)
    step, actor_steps = 0, 0
    if ctx.resume is not None:
        algo.load_state_dict(ctx.resume["agent"])
        if buffer is not None:
            buffer.load_state_dict(ctx.resume["buffer"])
        log.load_state(ctx.resume["log"])
        if "num_updates" not in ctx.resume["agent"]:  # a checkpoint from before the count
            algo.num_updates = sum(r["gradient_steps"] // (cfg.pop_size // 2) for r in log.rows if r["origin"] == "trained")
        set_rng_states(ctx.resume["rng"], rng)
        step, actor_steps = ctx.resume["step"], ctx.resume["actor_steps"]
    else:
        recorder.evaluate(0, act_with(algo))

    def store(i, obs, action, reward, next_obs, terminated):
        buffer.add(obs, action, reward, next_obs, terminated)

    def checkpoint():
        recorder.save_checkpoint({
            "step": step, "actor_steps": actor_steps, "agent": algo.state_dict(), "log": log.state(),
            "rng": rng_states(rng), **({"buffer": buffer.state_dict()} if buffer is not None else {}),
        })

    while step < steps:
        # 1. sample N actors
        population = algo.cem.ask()
        # 2. CEM-TD3: gradient steps for the first half, once start_steps steps were made
        gradient_steps = [0] * cfg.pop_size
        if algo.td3 is not None and step > cfg.start_steps and actor_steps > 0:
            gradient_steps = train_half_population(algo.td3, population, buffer, actor_steps, cfg.batch_size)
            algo.num_updates += (actor_steps // (cfg.pop_size // 2)) * (cfg.pop_size // 2)  # critic steps
        # 3. one episode each (no noise), into the buffer, counted; the budget can cut it short
        seeds = [int(s) for s in rng.integers(2**31, size=cfg.pop_size)]
        fitness, lengths, finished = population_episodes(
            algo.actor, population, envs, seeds, parallel=cfg.parallel_eval,
            on_step=store if buffer is not None else None, max_steps=steps - step,
        )
        step += int(lengths.sum())
        actor_steps = int(lengths.sum())
        # 4. refit on the N/2 best of the complete episodes
        check_fitness(fitness[finished], step, recorder)
        if finished.sum() >= algo.cem.n_elite:
            algo.cem.tell(population[finished], fitness[finished])
            algo.sync_mean()
        individuals = [
            {"origin": "trained" if g > 0 else "cem", "fitness": f, "env_steps": n, "gradient_steps": g}
            for f, n, g in zip(fitness, lengths, gradient_steps, strict=True)
        ]
        log.add_generation(step, individuals, algo.cem, told=finished)
        # 5. the learning-curve point: the CEM mean over eval_episodes episodes
        recorder.evaluate(step, act_with(algo))
        recorder.progress(step)
        checkpoint()
    return log.frame()
