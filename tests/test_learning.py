"""Small agents learn small tasks, with the library's default hyperparameters.

One seed of each check runs in CI; the others are slow checks (ERL_LITE_SLOW=1).
"""

import pytest

import erl_lite as erl

slow = pytest.mark.slow


@pytest.mark.parametrize(
    "algo, seed",
    [
        ("td3", 0),
        ("sac", 0),
        pytest.param("td3", 1, marks=slow),
        pytest.param("td3", 2, marks=slow),
        pytest.param("sac", 1, marks=slow),
        pytest.param("sac", 2, marks=slow),
    ],
)
def test_td3_and_sac_swing_up_the_pendulum_within_15000_steps(algo, seed):
    run = erl.train(algo, "Pendulum-v1", steps=15_000, seed=seed, progress=False)
    # an evaluation (10 episodes) at or before 15,000 steps reaches -200
    assert run.curve["return_mean"].max() >= -200, run.curve


@slow
def test_ddpg_improves_on_pendulum():
    run = erl.train("ddpg", "Pendulum-v1", steps=15_000, seed=0, progress=False)
    first, last = run.curve["return_mean"].iloc[0], run.curve["return_mean"].iloc[-1]
    assert last > first + 500, run.curve


def test_reinforce_improves_on_the_inverted_pendulum():
    run = erl.train(
        "reinforce",
        "InvertedPendulum-v5",
        steps=100_000,
        seed=0,
        progress=False,
        eval_every=10_000,
    )
    first, late = (
        run.curve["return_mean"].iloc[0],
        run.curve["return_mean"].iloc[-3:].max(),
    )
    assert late > 10 * first, run.curve


@slow
@pytest.mark.parametrize("algo", ["etd3", "cem-sac"])
def test_the_thesis_hybrids_balance_the_inverted_pendulum_within_30000_steps(algo):
    # book-scale settings: the task's short random warm-up (1,000 steps), 2,000 steps
    # per actor, one training episode per round
    run = erl.train(
        algo,
        "InvertedPendulum-v5",
        steps=30_000,
        seed=0,
        progress=False,
        budget_per_actor=2_000,
        episodes_per_round=1,
    )
    assert run.curve["return_mean"].max() >= 900, run.curve


@slow
@pytest.mark.parametrize("algo", ["cem-td3", "etd3", "cem-sac"])
def test_the_hybrids_improve_on_pendulum(algo):
    extra = {} if algo == "cem-td3" else {"budget_per_actor": 1_000}
    run = erl.train(algo, "Pendulum-v1", steps=20_000, seed=0, progress=False, **extra)
    first, best = (
        run.curve["return_mean"].iloc[0],
        run.curve["return_mean"].iloc[-3:].max(),
    )
    assert best > first + 400, run.curve
