import numpy as np
import pytest
import torch

from erl_lite import TD3, ReplayBuffer, TD3Config


def test_wraps_around_and_keeps_the_newest():
    buffer = ReplayBuffer(obs_dim=1, act_dim=1, capacity=5, seed=0)
    for i in range(8):
        buffer.add(np.array([i]), np.array([0.0]), float(i), np.array([i + 1]), False)
    assert len(buffer) == 5
    assert buffer.ptr == 3
    # slots 0..2 were overwritten by transitions 5, 6, 7; slots 3, 4 still hold 3, 4
    assert buffer.reward.tolist() == [5.0, 6.0, 7.0, 3.0, 4.0]
    assert set(buffer.sample(500).reward.tolist()) == {3.0, 4.0, 5.0, 6.0, 7.0}


def test_sample_shapes_and_dtypes():
    buffer = ReplayBuffer(obs_dim=3, act_dim=2, capacity=100, seed=0)
    for _ in range(10):
        buffer.add(np.ones(3), np.ones(2), 1.0, np.ones(3), False)
    batch = buffer.sample(32)
    assert batch.obs.shape == (32, 3) and batch.next_obs.shape == (32, 3)
    assert (
        batch.action.shape == (32, 2)
        and batch.reward.shape == (32,)
        and batch.done.shape == (32,)
    )
    assert all(t.dtype == torch.float32 for t in batch)


def test_empty_buffer_and_bad_capacity():
    with pytest.raises(ValueError, match="empty"):
        ReplayBuffer(1, 1, 10).sample(4)
    with pytest.raises(ValueError, match="positive"):
        ReplayBuffer(1, 1, 0)


def test_truncation_bootstraps_and_termination_does_not():
    """A time-limit truncation is stored with done = 0 (the target bootstraps), a
    termination with 1."""
    buffer = ReplayBuffer(obs_dim=1, act_dim=1, capacity=10, seed=0)
    # truncated
    buffer.add(np.array([0.0]), np.array([0.0]), 1.0, np.array([1.0]), terminated=False)
    buffer.add(np.array([0.0]), np.array([0.0]), 1.0, np.array([1.0]), terminated=True)
    assert buffer.done.tolist()[:2] == [0.0, 1.0]

    torch.manual_seed(0)
    agent = TD3(1, 1, TD3Config(hidden_sizes=(8,), gamma=0.9))
    batch = buffer.sample(64)
    y = agent.target(batch)
    truncated, terminated = batch.done == 0, batch.done == 1
    assert truncated.any() and terminated.any()
    assert torch.allclose(y[terminated], torch.ones(int(terminated.sum())))  # y = r
    # y = r + gamma Q'
    assert not torch.allclose(y[truncated], torch.ones(int(truncated.sum())))


def test_state_dict_round_trip():
    a = ReplayBuffer(2, 1, capacity=4, seed=3)
    for i in range(6):
        a.add(np.full(2, i), np.array([i]), i, np.full(2, i + 1), i % 2 == 0)
    b = ReplayBuffer(2, 1, capacity=4, seed=99)
    b.load_state_dict(a.state_dict())
    assert (b.ptr, len(b)) == (a.ptr, len(a))
    for x, y in zip(a.sample(16), b.sample(16), strict=True):
        assert torch.equal(x, y)
    with pytest.raises(ValueError, match="capacity"):
        ReplayBuffer(2, 1, capacity=8).load_state_dict(a.state_dict())
