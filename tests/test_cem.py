import numpy as np
import pytest

from erl_lite import SepCEM


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_converges_on_a_shifted_sphere_in_a_few_hundred_generations(seed):
    d = 50
    optimum = np.linspace(-5.0, 5.0, d) + 1.0
    cem = SepCEM(
        np.zeros(d),
        sigma_init=1.0,
        pop_size=20,
        extra_var=1e-2,
        extra_var_decay=0.97,
        extra_var_limit=1e-8,
        seed=seed,
    )
    start = np.linalg.norm(optimum)
    while cem.generation < 400 and np.linalg.norm(cem.mean - optimum) >= 1e-3 * start:
        population = cem.ask()
        cem.tell(population, -((population - optimum) ** 2).sum(axis=1))
    assert np.linalg.norm(cem.mean - optimum) < 1e-3 * start, (
        f"not converged after {cem.generation} generations"
    )


def test_weights_are_those_of_the_formula():
    cem = SepCEM(np.zeros(3), pop_size=10)
    i = np.arange(1, 6)
    expected = np.log(6) - np.log(i)
    assert np.allclose(cem.weights, expected / expected.sum())
    assert np.all(np.diff(cem.weights) < 0) and cem.weights.sum() == pytest.approx(1.0)
    assert SepCEM(np.zeros(3), pop_size=10, n_elite=3).weights.shape == (3,)


def test_one_step_closed_form_with_the_old_mean():
    """mu' = sum w_i z_i over the best N_e; var' = sum w_i (z_i - mu)^2 + eps (old
    mean)."""
    mean = np.array([1.0, -1.0])
    cem = SepCEM(mean, pop_size=4, extra_var=0.5)
    solutions = np.array([[0.0, 0.0], [2.0, 2.0], [4.0, -4.0], [1.0, 3.0]])
    fitness = np.array([1.0, 4.0, -2.0, 3.0])  # best: row 1, then row 3
    cem.tell(solutions, fitness)
    w = np.log(3) - np.log([1, 2])
    w /= w.sum()
    elites = solutions[[1, 3]]
    assert np.allclose(cem.mean, w @ elites)
    assert np.allclose(cem.var, w @ (elites - mean) ** 2 + 0.5)
    assert np.array_equal(cem.elite, [2.0, 2.0]) and cem.elite_fitness == 4.0
    # CEM-RL's code divides the spread by N_e
    code = SepCEM(mean, pop_size=4, extra_var=0.5, shrink_by_elites=True)
    code.tell(solutions, fitness)
    assert np.allclose(code.var, w @ (elites - mean) ** 2 / 2 + 0.5)


def test_a_quadratic_step_moves_the_mean_towards_the_optimum():
    rng = np.random.default_rng(0)
    cem = SepCEM(np.zeros(5), sigma_init=1.0, pop_size=100, seed=0)
    optimum = rng.normal(size=5) * 3
    population = cem.ask()
    cem.tell(population, -((population - optimum) ** 2).sum(1))
    assert np.linalg.norm(cem.mean - optimum) < np.linalg.norm(optimum)


def test_extra_variance_follows_its_decay():
    cem = SepCEM(
        np.zeros(4), extra_var=1e-3, extra_var_limit=1e-5, extra_var_decay=0.95
    )
    used = []
    for _ in range(30):
        # every solution at the mean: the new variance is exactly the extra variance in
        # use
        cem.tell(np.zeros((10, 4)), np.arange(10.0))
        used.append(cem.var[0])
    g = np.arange(30)
    assert np.allclose(used, 1e-5 + (1e-3 - 1e-5) * 0.95**g)
    assert cem.extra_var == pytest.approx(1e-5 + (1e-3 - 1e-5) * 0.95**30)


def test_elitism_reinserts_the_previous_best():
    cem = SepCEM(np.zeros(3), pop_size=6, elitism=True, seed=0)
    first = cem.ask()
    assert not np.any(np.all(first == 0, axis=1))  # no elite before the first tell
    fitness = -np.abs(first).sum(1)
    cem.tell(first, fitness)
    second = cem.ask()
    assert np.array_equal(second[-1], first[np.argmax(fitness)])
    assert not np.array_equal(
        SepCEM(np.zeros(3), pop_size=6, seed=0).ask()[-1], second[-1]
    )


def test_antithetic_samples_come_in_mirrored_pairs():
    cem = SepCEM(np.ones(3), pop_size=6, antithetic=True, seed=0)
    population = cem.ask()
    assert np.allclose(population[:3] + population[3:], 2.0)
    with pytest.raises(ValueError, match="even pop_size"):
        SepCEM(np.ones(3), pop_size=5, antithetic=True)


def test_ask_tell_are_reproducible_with_a_seed():
    def trajectory(seed):
        cem = SepCEM(np.zeros(8), pop_size=10, seed=seed)
        means = []
        for _ in range(5):
            population = cem.ask()
            cem.tell(population, -(population**2).sum(1))
            means.append(cem.mean)
        return np.array(means)

    assert np.array_equal(trajectory(3), trajectory(3))
    assert not np.array_equal(trajectory(3), trajectory(4))


def test_tell_accepts_a_merged_population_larger_than_pop_size():
    cem = SepCEM(np.zeros(2), pop_size=5, n_elite=5)
    merged = np.vstack([cem.ask(), cem.ask() + 10])
    cem.tell(merged, merged.sum(1))
    assert np.all(cem.mean > 5)  # the five best are the shifted half


def test_state_dict_round_trip():
    a = SepCEM(np.zeros(4), pop_size=6, elitism=True, seed=1)
    population = a.ask()
    a.tell(population, population.sum(1))
    b = SepCEM(np.zeros(4), pop_size=6, elitism=True, seed=9)
    b.load_state_dict(a.state_dict())
    assert np.array_equal(a.ask(), b.ask())
    assert np.array_equal(a.mean, b.mean) and a.extra_var == b.extra_var


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: SepCEM(np.zeros((2, 2))), "non-empty vector"),
        (
            lambda: SepCEM(np.zeros(3), pop_size=1),
            "pop_size must be an integer of at least 2, got 1",
        ),
        (
            lambda: SepCEM(np.zeros(3), pop_size=4.5),
            "pop_size must be an integer of at least 2, got 4.5",
        ),
        (lambda: SepCEM(np.array([0.0, np.nan])), "mean must be finite"),
        (lambda: SepCEM(np.zeros(3), sigma_init=np.nan), "sigma_init must be > 0"),
        (lambda: SepCEM(np.zeros(3), sigma_init=0.0), "sigma_init must be > 0"),
        (
            lambda: SepCEM(np.zeros(3), pop_size=4, n_elite=5),
            r"n_elite must be between 1 and pop_size \(4\), got 5",
        ),
        (
            lambda: SepCEM(np.zeros(3)).tell(np.zeros((10, 4)), np.zeros(10)),
            r"shape \(n, 3\)",
        ),
        (
            lambda: SepCEM(np.zeros(3)).tell(np.zeros((10, 3)), np.zeros(9)),
            "10 solutions but 9 fitness",
        ),
        (
            lambda: SepCEM(np.zeros(3)).tell(np.zeros((3, 3)), np.zeros(3)),
            "at least n_elite = 5",
        ),
        (
            lambda: SepCEM(np.zeros(3)).tell(np.zeros((10, 3)), np.full(10, np.nan)),
            "finite",
        ),
    ],
)
def test_errors(call, message):
    with pytest.raises(ValueError, match=message):
        call()
