"""compare: final performance, t-tests and IQM on run directories whose numbers the test
chose."""

import json
import subprocess
import sys

import matplotlib
import numpy as np
import pandas as pd
import pytest
from scipy import stats

import erl_lite as erl
from erl_lite.stats import iqm_with_ci, largest_drop

matplotlib.use("Agg")


def write_run(root, algo, env, seed, curve, budget, done=True):
    run = root / f"{algo}-{env}-seed{seed}"
    run.mkdir(parents=True)
    (run / "config.json").write_text(
        json.dumps({"algo": algo, "env": env, "seed": seed, "steps": budget})
    )
    steps, returns = zip(*curve, strict=True)
    wall_time = [step / 100 for step in steps]  # 100 steps per second
    pd.DataFrame(
        {
            "steps": steps,
            "return_mean": returns,
            "return_std": 0.0,
            "wall_time": wall_time,
        }
    ).to_csv(run / "curve.csv", index=False)
    if done:
        (run / "done").write_text("")


@pytest.fixture
def results(tmp_path):
    """td3 ends at 100, 110, 120; sac at 200, 220, 240 (its 1,000-step evaluation is
    past the budget of 900 for seed 0); etd3 evaluates at its own generation steps; one
    sac run is unfinished."""
    for seed, final in enumerate([100.0, 110.0, 120.0]):
        write_run(
            tmp_path,
            "td3",
            "Hopper-v5",
            seed,
            [(0, 0.0), (500, 50.0), (1000, final)],
            1000,
        )
        write_run(
            tmp_path,
            "sac",
            "Hopper-v5",
            seed,
            [(0, 0.0), (500, final), (1000, 2 * final)],
            1000,
        )
        write_run(
            tmp_path,
            "etd3",
            "Hopper-v5",
            seed,
            [(0, 0.0), (430 + seed, 60.0), (1000, final + 5)],
            1000,
        )
    write_run(
        tmp_path, "sac", "Hopper-v5", 3, [(0, 0.0), (500, 10.0)], 1000, done=False
    )
    write_run(tmp_path, "td3", "Walker2d-v5", 0, [(0, 0.0), (1000, 7.0)], 1000)
    return tmp_path


def test_final_performance_means_sds_and_t_tests_match_scipy(results):
    comparison = erl.compare(results)
    assert comparison.budget == 1000 and comparison.reference == "td3"
    table = comparison.table.set_index(["env", "algo"])
    # the library's order
    assert list(table.loc["Hopper-v5"].index) == ["td3", "sac", "etd3"]
    sac = table.loc[("Hopper-v5", "sac")]
    assert (
        sac["n"] == 3
        and sac["mean"] == pytest.approx(220.0)
        and sac["sd"] == pytest.approx(20.0)
    )
    student = stats.ttest_ind([200, 220, 240], [100, 110, 120], equal_var=True).pvalue
    welch = stats.ttest_ind([200, 220, 240], [100, 110, 120], equal_var=False).pvalue
    assert (
        sac["student_p"] == pytest.approx(student)
        and sac["welch_p"] == pytest.approx(welch)
        and sac["significant"]
    )
    etd3 = table.loc[("Hopper-v5", "etd3")]
    assert etd3["mean"] == pytest.approx(115.0) and not etd3["significant"]
    assert np.isnan(table.loc[("Hopper-v5", "td3"), "student_p"])
    assert comparison.incomplete == ["sac-Hopper-v5-seed3 (at 500 of 1000 steps)"]


def test_load_results_reads_every_evaluation_with_its_wall_time(results):
    table = erl.load_results(results)
    assert len(table) == 3 * 3 * 3 + 2 + 2
    assert list(table.columns) == [
        "algo",
        "env",
        "seed",
        "budget",
        "finished",
        "steps",
        "return_mean",
        "length_mean",
        "updates",
        "wall_time",
        "episodes",
        "run",
    ]
    assert (table["wall_time"] == table["steps"] / 100).all()
    # old curves: the columns they lack are NaN
    assert table["length_mean"].isna().all() and table["updates"].isna().all()
    assert (
        table.loc[table["run"].str.endswith("sac-Hopper-v5-seed3"), "finished"]
        .eq(False)
        .all()
    )


def test_the_budget_picks_the_last_evaluation_at_or_before_it(results):
    comparison = erl.compare(results, budget=900, reference="sac")
    final = comparison.final.set_index(["algo", "env", "seed"])
    assert (
        final.loc[("sac", "Hopper-v5", 0), "final"] == 100.0
        and final.loc[("sac", "Hopper-v5", 0), "steps"] == 500
    )
    assert final.loc[("etd3", "Hopper-v5", 2), "steps"] == 432
    assert comparison.incomplete == ["sac-Hopper-v5-seed3 (at 500 of 900 steps)"]
    assert 3 not in comparison.final["seed"].tolist()


def test_tables_as_text_markdown_and_figure(results):
    comparison = erl.compare(results, reference="td3")
    text = comparison.to_string()
    assert (
        "td3 (n=3)" in text
        and "220.0 ± 20.0 (p=" in text
        and "*" in text
        and "Interquartile mean" in text
    )
    markdown = comparison.to_markdown()
    assert (
        markdown.count("| task |") == 3
        and "**220.0 ± 20.0" in markdown
        and "Walker2d-v5" in markdown
    )
    figure = comparison.figure()
    assert [ax.get_title() for ax in figure.axes] == ["Hopper-v5", "Walker2d-v5"]
    # td3, sac (the unfinished run is left out of the table, not the curves), etd3
    assert len(figure.axes[0].get_lines()) == 3


def test_iqm_and_its_bootstrap_interval():
    values = np.array([0.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 1000.0])
    iqm, low, high = iqm_with_ci(values)
    # the outliers do not move it
    assert iqm == pytest.approx(np.mean([11.0, 12.0, 13.0, 14.0]))
    assert low <= iqm <= high and high < 1000
    assert iqm_with_ci(np.array([5.0, 5.0, 5.0])) == (5.0, 5.0, 5.0)
    assert iqm_with_ci(values) == iqm_with_ci(values)  # a fixed bootstrap seed


def test_compare_errors_say_what_is_valid(tmp_path, results):
    with pytest.raises(ValueError, match="not a directory of runs"):
        erl.compare(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no run directory with a curve"):
        erl.compare(tmp_path / "empty")
    with pytest.raises(
        ValueError, match="reference 'cem' has no run.*methods: td3, sac, etd3"
    ):
        erl.compare(results, reference="cem")
    with pytest.raises(ValueError, match="no run has reached 5,000 steps"):
        erl.compare(results, budget=5000)


def test_the_compare_command(results, tmp_path):
    figure = tmp_path / "curves.png"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "erl_lite",
            "compare",
            str(results),
            "--markdown",
            "--reference",
            "sac",
            "--figure",
            str(figure),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert (
        "t-test against sac" in result.stdout
        and "| Hopper-v5 |" in result.stdout
        and figure.stat().st_size > 10_000
    )
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "erl_lite",
            "compare",
            str(results),
            "--reference",
            "td4",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and "reference 'td4' has no run" in bad.stderr


def test_largest_drop_is_the_fall_below_the_running_peak():
    assert largest_drop([0.0, 10.0, 4.0, 12.0, 9.0, 15.0]) == 6.0  # 10 -> 4
    assert largest_drop([1.0, 2.0, 3.0]) == 0.0
    assert largest_drop([5.0, -5.0]) == 10.0


def test_lengths_updates_and_stability_are_read_from_new_curves(tmp_path):
    def write(algo, seed, returns, lengths, updates, label=None):
        run = tmp_path / f"{label or algo}-Hopper-v5-seed{seed}"
        run.mkdir()
        config = {
            "algo": algo,
            "env": "Hopper-v5",
            "seed": seed,
            "steps": 200,
            **({"label": label} if label else {}),
        }
        (run / "config.json").write_text(json.dumps(config))
        pd.DataFrame(
            {
                "steps": [0, 100, 200],
                "return_mean": returns,
                "return_std": 0.0,
                "length_mean": lengths,
                "updates": updates,
                "wall_time": 1.0,
            }
        ).to_csv(run / "curve.csv", index=False)
        (run / "done").write_text("")

    write("td3", 0, [0.0, 50.0, 20.0], [10, 80, 40], [0, 50, 150])  # drop 30
    write("td3", 1, [0.0, 40.0, 40.0], [10, 80, 60], [0, 50, 150])  # drop 0
    write(
        "td3",
        0,
        [0.0, 90.0, 100.0],
        [10, 80, 1000],
        [0, 150, 450],
        label="td3-3updates",
    )
    comparison = erl.compare(tmp_path)
    table = comparison.table.set_index("algo")
    # a label is a method of its own
    assert list(table.index) == ["td3", "td3-3updates"]
    assert (
        table.loc["td3", "drop"] == 15.0
        and table.loc["td3", "length"] == 50.0
        and table.loc["td3", "updates"] == 150.0
    )
    assert table.loc["td3-3updates", "updates"] == 450.0
    assert "drop 15, length 50, updates 0k" in comparison.to_string()
