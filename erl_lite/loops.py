"""The training loops of the gradient agents: off-policy (DDPG, TD3, SAC) and on-policy (REINFORCE)."""

from __future__ import annotations

import numpy as np

from .buffer import ReplayBuffer
from .session import Context, check_finite, episode_seed, rng_states, set_rng_states


def off_policy_loop(agent, ctx: Context) -> None:
    """The loop of DDPG, TD3 and SAC (thesis Algorithm 1, CEC Algorithm 1):

        for t = 1 .. steps:
            a = uniform(-1, 1) if t <= start_steps else agent.act(s)   (exploration)
            s', r, terminated, truncated = env.step(a); D <- D + (s, a, r, s', terminated)
            if t > start_steps: updates_per_step times: agent.update(sample of D)
            evaluate every eval_every steps (not counted, not buffered)
    """
    env, cfg, recorder, steps, loop_rng, resume = ctx.env, ctx.cfg, ctx.recorder, ctx.steps, ctx.rng, ctx.resume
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


def on_policy_loop(agent, ctx: Context) -> None:
    """The loop of REINFORCE: collect whole episodes until a batch of ``batch_size`` steps,
    update, discard the batch. An episode cut by the end of the budget counts as truncated."""
    env, cfg, recorder, steps, loop_rng, resume = ctx.env, ctx.cfg, ctx.recorder, ctx.steps, ctx.rng, ctx.resume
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
