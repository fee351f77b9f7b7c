"""The paper's protocol around a training loop you keep (TorchRL, RLlib, CleanRL-style scripts).

A learner that lives inside another library's loop cannot hand that loop to ``soc-bench
run``. :class:`Harness` schedules the epochs for it instead, evaluates a policy callable on
an evaluation env of its own, and writes the same files as ``soc-bench run``. So ``soc-bench
plot``, ``report``, ``table`` and ``compare`` treat the folder like any run::

    harness = Harness("catch24", "results/catch24-quick", method="my_dqn", seed=0,
                      eval_env=CatchFlatEnv(size=24))
    for epoch in harness.epochs():          # the epochs still to run (resumes after a kill)
        my_loop.train(epoch.train_steps)     # your loop, for exactly this many env steps
        epoch.evaluate(my_greedy_policy)     # obs -> action; writes the epoch's row
    harness.finish()

Evaluation follows the suite's protocol. Phase k resets the evaluation env with
:func:`~baselines.common.seeding.evaluation_seed` of the run's seed, as every built-in
learner does, so two methods of one seed play the same evaluation games. It counts
completed episodes only (:mod:`baselines.common.evaluation`). The policy must be the
method's evaluation policy: greedy, ``EVAL_EPSILON``, for the suite's protocol. A
Gymnasium env takes ``obs -> action``, a PettingZoo parallel env ``{agent: obs} -> {agent:
action}``.

The harness writes ``runs/<method>/seed_<k>/rows.csv`` after every epoch (atomically), then
a ``done`` marker, and merges ``results.csv``. ``config.json`` records the method with
``learner: "harness"`` and its description. A harness run resumes its rows after a kill:
:attr:`Harness.epochs_done` says how many epochs are stored, and :meth:`Harness.epochs`
starts after them. Restoring the learner's own state is the loop's job.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
from pettingzoo import ParallelEnv

from baselines.bench import results
from baselines.bench.experiments import METHOD_NAME, Method, with_methods
from baselines.bench.registry import HARNESS
from baselines.bench.runner import (
    BUDGETS,
    close_segment,
    get_experiment,
    open_segment,
    resolved_config,
    write_folder_config,
)
from baselines.common.evaluation import evaluate_flat, evaluate_parallel
from baselines.common.learner import EpochRecord, EvalResult
from baselines.common.seeding import default_eval_seed_base, evaluation_seed


@dataclass
class Epoch:
    """One epoch of a :class:`Harness` run: train for ``train_steps``, then call :meth:`evaluate`."""

    harness: Harness
    index: int
    """The epoch's number, from 0."""
    train_steps: int
    """Env steps to train for before evaluating."""
    started: float
    evaluated: bool = False

    def evaluate(self, policy: Callable[[Any], Any], env_steps: int | None = None) -> EvalResult:
        """Play the budget's evaluation steps with ``policy`` and write the epoch's row.

        ``env_steps`` is the training env steps done so far (default: ``train_steps`` per
        epoch, as the protocol asks). Raises ``ValueError`` if called twice.
        """
        if self.evaluated:
            raise ValueError(f"epoch {self.index} is already evaluated")
        return self.harness._evaluate(self, policy, env_steps)


class Harness:
    """Run ``method`` with ``seed`` of ``experiment`` at ``budget`` around a loop of your own.

    Args:
        experiment: an experiment name (``soc-bench list``).
        out: the results folder (shared with ``soc-bench run`` of the same experiment and
            budget, or a new one).
        method: the method's name in results.csv (letters, digits, ``_ . = , + -``).
        seed: the run's seed (the evaluation games depend on it).
        eval_env: the evaluation env, a Gymnasium env or a PettingZoo parallel env, used
            by the harness alone.
        budget: ``smoke``, ``quick`` or ``paper``.
        description: what the method is (library, algorithm, settings), recorded in config.json.

    Raises:
        ValueError: an unknown experiment or budget, a bad method name, a name the
            experiment already uses, or a folder of another run.
        TypeError: ``eval_env`` is neither kind of env.
    """

    def __init__(
        self,
        experiment: str,
        out: str | Path,
        method: str,
        seed: int,
        eval_env: gym.Env | ParallelEnv,
        budget: str = "quick",
        description: str = "",
    ) -> None:
        declared = get_experiment(experiment)
        if budget not in BUDGETS:
            raise ValueError(f"budget must be one of {BUDGETS}, got {budget!r}")
        if not isinstance(method, str) or not METHOD_NAME.match(method):
            raise ValueError(f"method name {method!r} must match {METHOD_NAME.pattern}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError(f"seed must be an int >= 0, got {seed!r}")
        if not isinstance(eval_env, gym.Env | ParallelEnv):
            raise TypeError(
                f"eval_env must be a Gymnasium env or a PettingZoo ParallelEnv, got {type(eval_env).__name__}"
            )
        self.method = Method(method, HARNESS, {"description": str(description), "eval_env": type(eval_env).__name__})
        self.experiment = with_methods(declared, [self.method], only=[method])
        self.budget_name, self.budget = budget, declared.budget(budget)
        self.seed, self.eval_env = seed, eval_env
        self.out = Path(out)
        config = resolved_config(self.experiment, budget, seed + 1, "cpu", "harness")
        config["seeds"] = [seed]
        write_folder_config(self.out, config)
        self.folder = results.run_dir(self.out, method, seed)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.rows = results.read_csv(self.folder / results.RUN_FILE)
        self._segments = [] if self.finished else open_segment(self.folder, len(self.rows))
        self._eval_base = default_eval_seed_base(seed)

    @property
    def epochs_done(self) -> int:
        """Epochs whose rows are stored."""
        return len(self.rows)

    @property
    def finished(self) -> bool:
        """Whether the run has its ``done`` marker."""
        return (self.folder / results.DONE_FILE).exists()

    def epochs(self) -> Iterator[Epoch]:
        """The epochs still to run, in order; each must be evaluated before the next is taken."""
        for index in range(self.epochs_done, self.budget.epochs):
            epoch = Epoch(self, index, self.budget.train_steps, time.perf_counter())
            yield epoch
            if not epoch.evaluated:
                raise ValueError(f"epoch {index} ended without evaluate(policy): the protocol needs one per epoch")

    def _evaluate(self, epoch: Epoch, policy: Callable[[Any], Any], env_steps: int | None) -> EvalResult:
        seed = evaluation_seed(self._eval_base, epoch.index)
        steps = self.budget.eval_steps
        if isinstance(self.eval_env, ParallelEnv):
            count = hasattr(self.eval_env, "possible_agents") and any(
                a.startswith("fruit_") for a in self.eval_env.possible_agents
            )
            result = evaluate_parallel(self.eval_env, policy, steps, seed, count_fruits=count)
        else:
            result = evaluate_flat(self.eval_env, policy, steps, seed)
        epoch.evaluated = True
        steps_done = (epoch.index + 1) * epoch.train_steps if env_steps is None else int(env_steps)
        record = EpochRecord.of(epoch.index, steps_done, time.perf_counter() - epoch.started, result)
        row = {"experiment": self.experiment.name, "method": self.method.name, "seed": self.seed, **record.as_row()}
        self.rows.append(row)
        results.write_csv_atomic(self.folder / results.RUN_FILE, self.rows)
        results.merge_results(self.out)
        return result

    def finish(self) -> list[dict[str, Any]]:
        """Mark the run done (every epoch evaluated) and return the folder's merged rows.

        Raises:
            ValueError: epochs are missing.
        """
        if self.epochs_done < self.budget.epochs:
            raise ValueError(f"{self.epochs_done} of {self.budget.epochs} epochs are evaluated; run the rest first")
        if not self.finished:
            close_segment(self.folder, self._segments)
        return results.merge_results(self.out)
