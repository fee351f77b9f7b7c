"""Figures laid out like the paper's, from a results folder (needs matplotlib).

Curves are the mean over seeds with a 95% bootstrap CI band, sweeps the mean final score
with its CI (:mod:`baselines.bench.statistics`); the legend gives each method's seeds.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from baselines.bench.analysis import curves, experiment_summaries
from baselines.bench.experiments import Experiment
from baselines.bench.statistics import Interval, curve_band


def _pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")  # files only, no display needed
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError("plots need matplotlib: pip install 'soc-envs[plots]'") from exc
    return plt


def _band(ax: Any, table: np.ndarray, label: str) -> None:
    """Mean curve over seeds with its 95% bootstrap CI band (none below MIN_SEEDS seeds); n in the legend."""
    epochs = np.arange(1, table.shape[1] + 1)
    mean, low, high = curve_band(table)
    ax.plot(epochs, mean, label=f"{label} (n={table.shape[0]})")
    if np.isfinite(low).any():
        ax.fill_between(epochs, low, high, alpha=0.2)


def _error_bars(intervals: list[Interval]) -> np.ndarray:
    """``float[2, n]`` distances from each value to its CI's ends (0 where there is no CI)."""
    below = [i.value - i.low if i.has_ci else 0.0 for i in intervals]
    above = [i.high - i.value if i.has_ci else 0.0 for i in intervals]
    return np.array([below, above])


def _reference_level(tables: dict[str, np.ndarray]) -> float:
    """The mean of a per-epoch reference column (upper bound, optimal steps) over all runs, on the epochs all have."""
    shortest = min(t.shape[1] for t in tables.values())
    return float(np.nanmean(np.concatenate([t[:, :shortest] for t in tables.values()])))


def _sweep_figure(plt: Any, experiment: Experiment, rows: list[dict[str, Any]], title: str) -> Any:
    """Final score against the swept value (and the communication probability for the penalty sweep)."""
    summaries = experiment_summaries(experiment, rows)
    has_comm = any(s.comm_prob is not None for s in summaries) and experiment.sweep == "comm_penalty"
    fig, axes = plt.subplots(1, 2 if has_comm else 1, figsize=(10 if has_comm else 5.5, 4), squeeze=False)
    x = [s.params[experiment.sweep] for s in summaries]
    axes[0, 0].errorbar(
        x, [s.final.value for s in summaries], yerr=_error_bars([s.final for s in summaries]), marker="o", capsize=3
    )
    axes[0, 0].set(xlabel=experiment.sweep, ylabel=f"final score (last {summaries[0].last_epochs} epochs)", title=title)
    if experiment.sweep in ("comm_reward", "comm_penalty") and min(x) >= 0 and max(x) > 0:
        axes[0, 0].set_xscale("symlog", linthresh=min(v for v in x if v > 0))
    if has_comm:
        comm = [Interval(np.nan, np.nan, np.nan, 0) if s.comm_prob is None else s.comm_prob for s in summaries]
        axes[0, 1].errorbar(x, [c.value for c in comm], yerr=_error_bars(comm), marker="o", capsize=3)
        axes[0, 1].set(xlabel=experiment.sweep, ylabel="communication probability", ylim=(-0.05, 1.05))
        axes[0, 1].set_xscale("symlog", linthresh=min(v for v in x if v > 0))
    return fig


def _score_and_steps_figure(plt: Any, experiment: Experiment, rows: list[dict[str, Any]], title: str) -> Any:
    """Score and steps per episode, side by side, with the experiment's reference level as a dashed line.

    Pac-Boy (``kind == "pac_boy"``): the score's upper bound; the fruit examples
    (``"score_steps"``): the optimal number of steps, and the score is the share of episodes completed.
    """
    score, steps = curves(rows), curves(rows, "steps_per_episode")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), squeeze=False)
    for method in (m.name for m in experiment.methods):
        if method in score:
            _band(axes[0, 0], score[method], method)
            _band(axes[0, 1], steps[method], method)
    if experiment.kind == "pac_boy":
        axes[0, 0].set(xlabel="epoch", ylabel="score per episode", title=title)
        reference, ax, label = curves(rows, "upper_bound"), axes[0, 0], "upper bound"
    else:
        axes[0, 0].set(xlabel="epoch", ylabel="episodes completed (score)", title=title, ylim=(-0.05, 1.05))
        reference, ax, label = curves(rows, "optimal_steps"), axes[0, 1], "optimal (mean)"
    axes[0, 1].set(xlabel="epoch", ylabel="steps per episode")
    if reference:
        ax.axhline(_reference_level(reference), color="black", linestyle="--", label=label)
    axes[0, 0].legend()
    if experiment.kind != "pac_boy":
        axes[0, 1].legend()
    return fig


def _score_figure(plt: Any, experiment: Experiment, rows: list[dict[str, Any]], title: str) -> Any:
    """Score per epoch of every method (Catch's figures)."""
    score = curves(rows)
    fig, axes = plt.subplots(1, 1, figsize=(5.5, 4), squeeze=False)
    for method in (m.name for m in experiment.methods):
        if method in score:
            _band(axes[0, 0], score[method], method)
    axes[0, 0].set(xlabel="epoch", ylabel="score per episode", title=title, ylim=(-1.05, 1.05))
    axes[0, 0].legend()
    return fig


def plot_experiment(experiment: Experiment, rows: list[dict[str, Any]], out: Path, budget: str = "") -> Path:
    """Write ``out/<experiment>.png``, laid out by the experiment's kind, and return its path."""
    plt = _pyplot()
    out.mkdir(parents=True, exist_ok=True)
    seeds = max((t.shape[0] for t in curves(rows).values()), default=0)
    title = f"{experiment.name} ({budget} budget, {seeds} seed{'s' if seeds != 1 else ''}; mean, 95% CI)"
    if experiment.kind == "sweep":
        fig = _sweep_figure(plt, experiment, rows, title)
    elif experiment.kind in ("pac_boy", "score_steps"):
        fig = _score_and_steps_figure(plt, experiment, rows, title)
    else:
        fig = _score_figure(plt, experiment, rows, title)
    fig.tight_layout()
    path = out / f"{experiment.name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_curves(rows: list[dict[str, Any]], order: list[str], path: Path, title: str) -> Path:
    """Score per epoch of every method in ``order``, mean with 95% CI bands, on one axis; write ``path``."""
    plt = _pyplot()
    score = curves(rows)
    fig, ax = plt.subplots(1, 1, figsize=(7, 4.5))
    for method in order:
        if method in score:
            _band(ax, score[method], method)
    ax.set(xlabel="epoch", ylabel="score per episode", title=f"{title} (mean, 95% CI)")
    ax.legend(fontsize="small")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
