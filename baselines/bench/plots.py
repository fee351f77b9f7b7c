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


def plot_experiment(experiment: Experiment, rows: list[dict[str, Any]], out: Path, budget: str = "") -> Path:
    """Write ``out/<experiment>.png`` and return its path."""
    plt = _pyplot()
    out.mkdir(parents=True, exist_ok=True)
    order = [m.name for m in experiment.methods]
    score = curves(rows)
    seeds = max((t.shape[0] for t in score.values()), default=0)
    title = f"{experiment.name} ({budget} budget, {seeds} seed{'s' if seeds != 1 else ''}; mean, 95% CI)"
    if experiment.kind == "sweep":
        summaries = experiment_summaries(experiment, rows)
        has_comm = any(s.comm_prob is not None for s in summaries) and experiment.sweep == "comm_penalty"
        fig, axes = plt.subplots(1, 2 if has_comm else 1, figsize=(10 if has_comm else 5.5, 4), squeeze=False)
        x = [s.params[experiment.sweep] for s in summaries]
        axes[0, 0].errorbar(
            x, [s.final.value for s in summaries], yerr=_error_bars([s.final for s in summaries]), marker="o", capsize=3
        )
        axes[0, 0].set(
            xlabel=experiment.sweep, ylabel=f"final score (last {summaries[0].last_epochs} epochs)", title=title
        )
        if experiment.sweep in ("comm_reward", "comm_penalty") and min(x) >= 0 and max(x) > 0:
            axes[0, 0].set_xscale("symlog", linthresh=min(v for v in x if v > 0))
        if has_comm:
            comm = [Interval(np.nan, np.nan, np.nan, 0) if s.comm_prob is None else s.comm_prob for s in summaries]
            axes[0, 1].errorbar(x, [c.value for c in comm], yerr=_error_bars(comm), marker="o", capsize=3)
            axes[0, 1].set(xlabel=experiment.sweep, ylabel="communication probability", ylim=(-0.05, 1.05))
            axes[0, 1].set_xscale("symlog", linthresh=min(v for v in x if v > 0))
    elif experiment.kind == "pac_boy":
        steps = curves(rows, "steps_per_episode")
        upper = curves(rows, "upper_bound")
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), squeeze=False)
        for method in order:
            if method in score:
                _band(axes[0, 0], score[method], method)
                _band(axes[0, 1], steps[method], method)
        if upper:
            shortest = min(t.shape[1] for t in upper.values())
            bound = np.nanmean(np.concatenate([u[:, :shortest] for u in upper.values()]))
            axes[0, 0].axhline(bound, color="black", linestyle="--", label="upper bound")
        axes[0, 0].set(xlabel="epoch", ylabel="score per episode", title=title)
        axes[0, 1].set(xlabel="epoch", ylabel="steps per episode")
        axes[0, 0].legend()
    elif experiment.kind == "score_steps":
        steps = curves(rows, "steps_per_episode")
        optimal = curves(rows, "optimal_steps")
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), squeeze=False)
        for method in order:
            if method in score:
                _band(axes[0, 0], score[method], method)
                _band(axes[0, 1], steps[method], method)
        if optimal:
            shortest = min(t.shape[1] for t in optimal.values())
            best = np.nanmean(np.concatenate([o[:, :shortest] for o in optimal.values()]))
            axes[0, 1].axhline(best, color="black", linestyle="--", label="optimal (mean)")
        axes[0, 0].set(xlabel="epoch", ylabel="episodes completed (score)", title=title, ylim=(-0.05, 1.05))
        axes[0, 1].set(xlabel="epoch", ylabel="steps per episode")
        axes[0, 0].legend()
        axes[0, 1].legend()
    else:
        fig, axes = plt.subplots(1, 1, figsize=(5.5, 4), squeeze=False)
        for method in order:
            if method in score:
                _band(axes[0, 0], score[method], method)
        axes[0, 0].set(xlabel="epoch", ylabel="score per episode", title=title, ylim=(-1.05, 1.05))
        axes[0, 0].legend()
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
