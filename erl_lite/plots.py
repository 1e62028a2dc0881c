"""Pictures the chapters share: learning curves with a band over seeds."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import pandas as pd


def curves_over_seeds(curves: Sequence[pd.DataFrame]) -> pd.DataFrame:
    """Mean and standard deviation over seeds of ``return_mean`` at each evaluation step.

    Runs are aligned on their evaluation steps; a step that some runs lack is dropped.
    """
    frames = [c.set_index("steps")["return_mean"] for c in curves]
    table = pd.concat(frames, axis=1, join="inner")
    return pd.DataFrame({"steps": table.index, "mean": table.mean(axis=1).to_numpy(), "std": table.std(axis=1, ddof=0).to_numpy(), "runs": table.shape[1]})


def plot_learning_curves(runs: Mapping[str, Sequence], ax: plt.Axes | None = None, title: str | None = None) -> plt.Axes:
    """One line per method: the mean evaluation return over seeds, with a band of one SD.

    ``runs`` maps a label to a list of ``Run`` objects (or curve DataFrames), one per seed.
    """
    ax = ax or plt.gca()
    for label, items in runs.items():
        curves = [getattr(item, "curve", item) for item in items]
        summary = curves_over_seeds(curves)
        line, = ax.plot(summary["steps"], summary["mean"], label=f"{label} ({summary['runs'].iloc[0]} seeds)" if len(curves) > 1 else label)
        ax.fill_between(summary["steps"], summary["mean"] - summary["std"], summary["mean"] + summary["std"], color=line.get_color(), alpha=0.2)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("evaluation return")
    if title:
        ax.set_title(title)
    ax.legend()
    ax.grid(alpha=0.3)
    return ax


__all__ = ["curves_over_seeds", "plot_learning_curves"]
