"""Comparing methods as the thesis does: final performance over seeds and Student's t-test.

    comparison = erl.compare("runs/hopper", budget=100_000, reference="td3")
    comparison.table          # one row per (env, algo): n, mean, sd, p-values, IQM and its CI
    print(comparison.to_markdown())
    comparison.figure()       # learning curves, one panel per task

The final performance of a run is its last evaluation at or before the budget (thesis 4.2:
the average return of the evaluation episodes). Per method and task, the table gives the mean
and standard deviation over seeds, the p-values of Student's two-sample t-test (equal
variances, as in the thesis) and of Welch's test against the reference method, and the
interquartile mean (the mean of the middle half of the seeds, ``scipy.stats.trim_mean(x,
0.25)``) with a 95% percentile-bootstrap confidence interval, the summary that Agarwal et al.
(2021) recommend for few seeds.
"""

from __future__ import annotations

import json
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy import stats

from .plots import plot_learning_curves
from .rundir import read_curve_file
from .training import ALGORITHMS

ALPHA = 0.05  # the significance level of the marks in the tables


def load_results(paths: str | Path | Sequence[str | Path]) -> pd.DataFrame:
    """Every run directory under ``paths`` (at any depth), one row per evaluation.

    Columns: algo (the method: the run's label if it was given one, e.g. a compute-matched
    baseline, else its algorithm), env, seed, budget (the run's ``steps``), finished, steps,
    return_mean, length_mean (mean evaluation episode length), updates (gradient updates made
    so far), episodes (evaluation episodes per point), wall_time (seconds of training when the evaluation was made), run (the
    directory). Runs made before episode lengths and updates were recorded have NaN there.
    Directories without a curve yet are skipped; a run found twice counts once.
    """
    roots = [Path(paths)] if isinstance(paths, (str, Path)) else [Path(p) for p in paths]
    for root in roots:
        if not root.is_dir():
            raise ValueError(f"{root} is not a directory of runs (give a sweep's --out directory)")
    frames = []
    config_paths = sorted({p.resolve() for root in roots for p in root.rglob("config.json")})
    for config_path in config_paths:
        run_dir = config_path.parent
        curve_path = run_dir / "curve.csv"
        if not curve_path.exists():
            continue
        try:
            config = json.loads(config_path.read_text())
            missing = [k for k in ("algo", "env", "seed", "steps") if k not in config]
            if missing:
                raise ValueError(f"it lacks {', '.join(missing)}")
        except (ValueError, UnicodeDecodeError) as err:
            raise ValueError(f"{config_path} is not a run's configuration ({err}); repair or remove that run directory") from None
        curve = read_curve_file(curve_path)
        if curve.empty:
            continue
        frames.append(curve[["steps", "return_mean", "length_mean", "updates", "wall_time"]].assign(
            algo=config.get("label") or config["algo"], env=config["env"], seed=int(config["seed"]), budget=int(config["steps"]),
            finished=(run_dir / "done").exists(), episodes=int(config.get("eval_episodes", 10)), run=str(run_dir)))
    if not frames:
        raise ValueError(f"no run directory with a curve under {', '.join(map(str, roots))}")
    columns = ["algo", "env", "seed", "budget", "finished", "steps", "return_mean", "length_mean", "updates", "wall_time", "episodes", "run"]
    return pd.concat(frames, ignore_index=True)[columns]


def final_performance(results: pd.DataFrame, budget: int) -> tuple[pd.DataFrame, list[str]]:
    """The last evaluation at or before ``budget`` of every run that got there.

    Returns the per-run table (algo, env, seed, steps, final, length, updates, peak, drop)
    and the runs left out because they have not reached the budget yet. ``length`` and
    ``updates`` are those of the final evaluation; ``peak`` is the best evaluation up to the
    budget and ``drop`` the largest fall of the curve below its running peak (``largest_drop``).
    """
    rows, incomplete = [], []
    for run, curve in results.groupby("run", sort=True):
        first = curve.iloc[0]
        last_step = int(curve["steps"].max())
        if first["finished"] and last_step != first["budget"]:  # a finished run's curve ends at its budget
            incomplete.append(f"{Path(run).name} (finished, but its curve.csv ends at step {last_step} of {first['budget']}: damaged)")
            continue
        if last_step < budget:
            incomplete.append(f"{Path(run).name} (at {last_step} of {budget} steps)")
            continue
        before = curve[curve["steps"] <= budget].sort_values("steps")
        last = before.iloc[-1]
        returns = before["return_mean"].to_numpy()
        rows.append({"algo": first["algo"], "env": first["env"], "seed": int(first["seed"]), "steps": int(last["steps"]),
                     "final": float(last["return_mean"]), "length": float(last["length_mean"]), "updates": float(last["updates"]),
                     "peak": float(returns.max()), "drop": largest_drop(returns)})
    return pd.DataFrame(rows, columns=FINAL_COLUMNS), incomplete


FINAL_COLUMNS = ["algo", "env", "seed", "steps", "final", "length", "updates", "peak", "drop"]


def largest_drop(returns) -> float:
    """The stability figure of a learning curve: the largest fall of the evaluation return
    below its running peak, max_t (max_{s <= t} R_s - R_t) (0 for a curve that never falls)."""
    returns = np.asarray(returns, dtype=float)
    if returns.size == 0:
        return float("nan")
    return float(np.max(np.maximum.accumulate(returns) - returns))


def iqm_with_ci(values: np.ndarray, confidence: float = 0.95, resamples: int = 10_000, seed: int = 0) -> tuple[float, float, float]:
    """The interquartile mean and its percentile-bootstrap confidence interval."""
    values = np.asarray(values, dtype=float)
    iqm = float(stats.trim_mean(values, 0.25))
    if len(values) < 2 or np.all(values == values[0]):
        return iqm, iqm, iqm
    result = stats.bootstrap((values,), lambda x, axis=-1: stats.trim_mean(x, 0.25, axis=axis), confidence_level=confidence,
                             n_resamples=resamples, method="percentile", rng=np.random.default_rng(seed))
    return iqm, float(result.confidence_interval.low), float(result.confidence_interval.high)


def t_tests(values: np.ndarray, reference: np.ndarray) -> tuple[float, float]:
    """p-values of Student's (equal variances) and Welch's two-sample t-tests, two-sided."""
    if len(values) < 2 or len(reference) < 2:
        return float("nan"), float("nan")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # identical samples: p is nan, not an error
        student = stats.ttest_ind(values, reference, equal_var=True).pvalue
        welch = stats.ttest_ind(values, reference, equal_var=False).pvalue
    return float(student), float(welch)


@dataclass
class Comparison:
    """The result of ``compare``: the tables, and the curves behind them.

    Attributes
    ----------
    table : pandas.DataFrame
        One row per (env, algo): n, mean, sd, student_p, welch_p (against ``reference``),
        significant (Student's p < 0.05), iqm, iqm_low, iqm_high, and the means over seeds of
        the final evaluation's episode length (length), the gradient updates made (updates)
        and the stability figure (drop: the largest fall below the running peak).
    final : pandas.DataFrame
        The final performance of every run (see ``final_performance``).
    budget : int
    reference : str
    incomplete : list of str
        Runs left out because they have not reached the budget.
    results : pandas.DataFrame
        Every evaluation of every run (``load_results``).
    """

    table: pd.DataFrame
    final: pd.DataFrame
    budget: int
    reference: str
    incomplete: list[str] = field(default_factory=list)
    results: pd.DataFrame | None = None

    def wide(self, markdown: bool = False) -> pd.DataFrame:
        """The thesis' layout: a row per task, a column per method (mean ± SD, p against the reference)."""
        out = {}
        for (env, algo), row in self.table.set_index(["env", "algo"]).iterrows():
            cell = f"{row['mean']:.1f} ± {row['sd']:.1f}" if row["n"] > 1 else f"{row['mean']:.1f}"
            if algo != self.reference and np.isfinite(row["student_p"]):
                mark = "*" if row["significant"] else ""
                cell += f" (p={row['student_p']:.3f}{mark}, Welch {row['welch_p']:.3f})"
                if markdown and row["significant"]:
                    cell = f"**{cell}**"
            out.setdefault(env, {})[f"{algo} (n={int(row['n'])})"] = cell
        return pd.DataFrame.from_dict(out, orient="index").fillna("")

    def iqm_wide(self) -> pd.DataFrame:
        out = {}
        for (env, algo), row in self.table.set_index(["env", "algo"]).iterrows():
            out.setdefault(env, {})[algo] = f"{row['iqm']:.1f} [{row['iqm_low']:.1f}, {row['iqm_high']:.1f}]"
        return pd.DataFrame.from_dict(out, orient="index").fillna("")

    def stability_wide(self) -> pd.DataFrame:
        """Per task and method: the largest drop after the peak, the final episode length and the
        gradient updates (means over seeds; "?" for runs that predate the record)."""
        out = {}
        for (env, algo), row in self.table.set_index(["env", "algo"]).iterrows():
            length = f"{row['length']:.0f}" if np.isfinite(row["length"]) else "?"
            updates = f"{row['updates'] / 1000:.0f}k" if np.isfinite(row["updates"]) else "?"
            out.setdefault(env, {})[algo] = f"drop {row['drop']:.0f}, length {length}, updates {updates}"
        return pd.DataFrame.from_dict(out, orient="index").fillna("")

    def caption(self) -> str:
        episodes = sorted(set(self.results["episodes"])) if self.results is not None and "episodes" in self.results else []
        of = f" ({'/'.join(map(str, episodes))} episodes)" if episodes else ""
        text = (f"Final performance at {self.budget:,} steps: mean ± SD over seeds of the last evaluation{of} at or before "
                f"the budget; p: two-sided Student's t-test against {self.reference} (and Welch's); * p < {ALPHA}.")
        if self.incomplete:
            text += f" Left out (budget not reached): {', '.join(self.incomplete)}."
        return text

    def to_string(self) -> str:
        return "\n\n".join([self.caption(), self.wide().to_string(), "Interquartile mean [95% bootstrap CI]:", self.iqm_wide().to_string(),
                            STABILITY_CAPTION, self.stability_wide().to_string()])

    def to_markdown(self) -> str:
        return "\n\n".join([self.caption(), markdown_table(self.wide(markdown=True), "task"), "Interquartile mean [95% bootstrap CI]:",
                            markdown_table(self.iqm_wide(), "task"), STABILITY_CAPTION, markdown_table(self.stability_wide(), "task")])

    def figure(self, width: float = 5.0) -> plt.Figure:
        """The learning curves: one panel per task, a line and a band of one SD per method."""
        envs = list(dict.fromkeys(self.table["env"]))
        fig, axes = plt.subplots(1, len(envs), figsize=(width * len(envs), 3.8), squeeze=False)
        for ax, env in zip(axes[0], envs, strict=True):
            part = self.results[(self.results["env"] == env) & (self.results["steps"] <= self.budget)]
            runs = {algo: [c[["steps", "return_mean"]] for _, c in part[part["algo"] == algo].groupby("run")]
                    for algo in ordered_methods(part["algo"])}
            plot_learning_curves(runs, ax=ax, title=env)
        fig.tight_layout()
        return fig


STABILITY_CAPTION = ("Stability and cost, means over seeds: drop, the largest fall of the evaluation return below its running "
                     "peak; length, the final evaluation's mean episode length; updates, the gradient updates (critic "
                     "mini-batches) made by the budget.")


def markdown_table(frame: pd.DataFrame, index_name: str) -> str:
    header = [index_name, *map(str, frame.columns)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for index, row in frame.iterrows():
        lines.append("| " + " | ".join([str(index), *map(str, row.tolist())]) + " |")
    return "\n".join(lines)


def ordered_methods(algos) -> list[str]:
    """The methods present, in the order of the algorithm table (then any others)."""
    present = list(dict.fromkeys(algos))
    return [a for a in ALGORITHMS if a in present] + [a for a in present if a not in ALGORITHMS]


def compare(path: str | Path | Sequence[str | Path] | pd.DataFrame, budget: int | None = None, reference: str | None = None) -> Comparison:
    """Final performance per method and task, with t-tests against ``reference`` and the IQM.

    Parameters
    ----------
    path : path, list of paths, or DataFrame
        Directories of run directories (a sweep's ``out``), or ``load_results``' table.
    budget : int, optional
        Compare at this many environment steps; default: the smallest budget of the runs.
    reference : str, optional
        The method the others are tested against; default: the first present in
        ``erl_lite.ALGORITHMS`` order (TD3 before SAC before the hybrids).

    Returns
    -------
    Comparison
    """
    results = path if isinstance(path, pd.DataFrame) else load_results(path)
    if budget is None:
        budget = int(results["budget"].min())
    if isinstance(budget, bool) or not isinstance(budget, (int, np.integer)) or budget <= 0:
        raise ValueError(f"budget must be a positive number of steps, got {budget!r}")
    final, incomplete = final_performance(results, int(budget))
    if final.empty:
        raise ValueError(f"no run has reached {budget:,} steps yet; runs: {', '.join(incomplete)}")
    methods = ordered_methods(final["algo"])
    reference = reference or methods[0]
    if reference not in methods:
        raise ValueError(f"reference {reference!r} has no run at this budget; methods: {', '.join(methods)}")
    rows = []
    for env in dict.fromkeys(final["env"]):
        here = final[final["env"] == env]
        ref_values = here.loc[here["algo"] == reference, "final"].to_numpy()
        for algo in ordered_methods(here["algo"]):
            values = here.loc[here["algo"] == algo, "final"].to_numpy()
            student, welch = t_tests(values, ref_values) if algo != reference else (float("nan"), float("nan"))
            iqm, low, high = iqm_with_ci(values)
            runs = here[here["algo"] == algo]
            rows.append({"env": env, "algo": algo, "n": len(values), "mean": values.mean(), "sd": values.std(ddof=1) if len(values) > 1 else float("nan"),
                         "student_p": student, "welch_p": welch, "significant": bool(student < ALPHA), "iqm": iqm, "iqm_low": low, "iqm_high": high,
                         "length": runs["length"].mean(), "updates": runs["updates"].mean(), "drop": runs["drop"].mean()})
    return Comparison(pd.DataFrame(rows), final, int(budget), reference, incomplete, results)


__all__ = ["ALPHA", "Comparison", "compare", "final_performance", "iqm_with_ci", "largest_drop", "load_results", "t_tests"]
