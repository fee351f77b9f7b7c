"""Our DQN against SB3's on flat Catch, and SoC against flat: speed and learning curves.

Three parts (``--part``), each writing to ``docs/results/``:

- ``speed``: env steps/s of our :class:`FlatDQNCatch` and of SB3's ``DQN`` with the same
  network (our :class:`~baselines.sb3.extractors.PaperConvExtractor` as SB3's features
  extractor, ``net_arch=[]``) and the
  same hyper-parameters on flat Catch 24, one torch thread, measured after
  ``learning_starts`` -> ``dqn_speed_catch24.csv``.
- ``curves``: learning curves, 1000 training steps then a 1000-step evaluation (epsilon
  0.05) per epoch, for our flat DQN and SB3's DQN, 3 seeds each ->
  ``flat_dqn_vs_sb3_catch24.csv`` / ``.png`` (mean and min-max band over seeds).
- ``soc``: the same protocol for :class:`SoCDQNCatch` against our flat DQN ->
  ``soc_vs_flat_catch24.csv`` / ``.png``.

Runs go to a process pool (``--workers``, default 2 for a 2-core machine), each with
``torch.set_num_threads(1)``. ``--part plot`` redraws the figures from the CSVs.

    python examples/compare_flat_dqn_sb3.py --part all --epochs 60        # what docs/ shows
    python examples/compare_flat_dqn_sb3.py --part curves --epochs 60 --seeds 3 4 5 --suffix _seeds345
    python examples/compare_flat_dqn_sb3.py --part agreement   # pools every curve file: statistics + figure
"""

from __future__ import annotations

import argparse
import csv
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from baselines.bench.speed_refs import make_sb3_dqn
from baselines.common.evaluation import evaluate_flat
from baselines.dqn.agent import DQNConfig
from baselines.dqn.catch import EVAL_EPSILON, FlatDQNCatch, SoCDQNCatch
from soc_envs.envs.flat import CatchFlatEnv

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results"
SIZE = 24
EPOCH_STEPS = 1000
EVAL_STEPS = 1000


def make_sb3(config: DQNConfig, seed: int, total_steps: int) -> DQN:
    """SB3's DQN with our network and ``config``'s hyper-parameters on flat Catch 24, annealing as ours."""
    return make_sb3_dqn(config, SIZE, seed, exploration_fraction=config.epsilon_anneal_steps / total_steps)


class EpochEval(BaseCallback):
    """Every ``EPOCH_STEPS`` SB3 steps: our evaluation protocol (epsilon 0.05, own env and RNG)."""

    def __init__(self, seed: int, rows: list[dict]) -> None:
        super().__init__()
        self.eval_env = CatchFlatEnv(size=SIZE)
        self.seed_base = 1_000_000 + 1000 * seed
        self.rows = rows
        self.phase = 0
        self.start = _now()

    def _policy(self, rng: np.random.Generator):
        q_net = self.model.q_net

        def policy(obs: np.ndarray) -> int:
            explore, random_action = rng.random() < EVAL_EPSILON, int(rng.integers(3))
            if explore:
                return random_action
            with torch.inference_mode():
                return int(q_net(torch.as_tensor(obs[None])).argmax(dim=1)[0])

        return policy

    def _on_step(self) -> bool:
        if self.num_timesteps % EPOCH_STEPS == 0:
            seed = self.seed_base + self.phase
            result = evaluate_flat(self.eval_env, self._policy(np.random.default_rng([seed, 1])), EVAL_STEPS, seed)
            self.phase += 1
            self.rows.append(_row(self.phase - 1, self.num_timesteps, result.score, self.start))
        return True


def _row(epoch: int, steps: int, score: float, start: tuple[float, float]) -> dict:
    wall, cpu = time.perf_counter() - start[0], time.process_time() - start[1]
    return {"epoch": epoch, "env_steps": steps, "score": score, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}


def _now() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def run_curve(learner_name: str, seed: int, epochs: int) -> list[dict]:
    """One learning curve: ``epochs`` x (1000 training steps, 1000 evaluation steps)."""
    torch.set_num_threads(1)
    rows: list[dict] = []
    config = DQNConfig()
    if learner_name == "sb3_dqn":
        model = make_sb3(config, seed, epochs * EPOCH_STEPS)
        model.learn(epochs * EPOCH_STEPS, callback=EpochEval(seed, rows))
    else:
        learner = (SoCDQNCatch if learner_name == "soc_dqn" else FlatDQNCatch)(size=SIZE, seed=seed, config=config)
        start = _now()
        for epoch in range(epochs):
            learner.train(EPOCH_STEPS)
            rows.append(_row(epoch, learner.env_steps, learner.evaluate(EVAL_STEPS).score, start))
    return [{"learner": learner_name, "seed": seed, **row} for row in rows]


def run_speed(which: str, steps: int) -> dict:
    """Env steps/s of training after ``learning_starts`` (one thread, no evaluation).

    Reports wall-clock and CPU (``time.process_time``) rates: on a shared machine the CPU
    rate is the one that does not depend on what else runs.
    """
    torch.set_num_threads(1)
    config = DQNConfig()
    warmup = config.learning_starts + 100
    if which == "sb3_dqn":
        model = make_sb3(config, 0, warmup + steps)
        model.learn(warmup, reset_num_timesteps=False)
        train = lambda: model.learn(steps, reset_num_timesteps=False)  # noqa: E731
    else:
        learner = FlatDQNCatch(size=SIZE, seed=0, config=config)
        learner.train(warmup)
        train = lambda: learner.train(steps)  # noqa: E731
    wall, cpu = time.perf_counter(), time.process_time()
    train()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {
        "learner": which,
        "steps": steps,
        "wall_s": round(wall, 2),
        "cpu_s": round(cpu, 2),
        "steps_per_wall_s": round(steps / wall, 1),
        "steps_per_cpu_s": round(steps / cpu, 1),
    }


def _write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    print("wrote", path)


def plot(csv_path: Path, title: str) -> None:
    """Mean over seeds and the min-max band, one line per learner."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(csv_path) as f:
        rows = list(csv.DictReader(f))
    fig, ax = plt.subplots(figsize=(7, 4))
    colors = {"flat_dqn": "tab:blue", "sb3_dqn": "tab:orange", "soc_dqn": "tab:green"}
    for name in dict.fromkeys(r["learner"] for r in rows):
        by_epoch: dict[int, list[float]] = {}
        for r in rows:
            if r["learner"] == name:
                by_epoch.setdefault(int(r["epoch"]), []).append(float(r["score"]))
        epochs = np.array(sorted(by_epoch)) + 1
        scores = [np.array(by_epoch[e - 1]) for e in epochs]
        mean = np.array([s.mean() for s in scores])
        color = colors.get(name)
        ax.plot(epochs, mean, color=color, label=f"{name} (mean of {len(scores[0])} seeds, min-max band)")
        ax.fill_between(epochs, [s.min() for s in scores], [s.max() for s in scores], color=color, alpha=0.2)
    ax.axhline(-0.91, color="grey", linestyle=":", label="random policy")
    ax.set(
        xlabel="epoch (1000 training steps)",
        ylabel="mean score per episode (eps 0.05)",
        title=title,
        ylim=(-1.05, 1.05),
    )
    ax.legend(loc="upper left", fontsize="small")
    fig.tight_layout()
    png = csv_path.with_suffix(".png")
    fig.savefig(png, dpi=120)
    print("wrote", png)


def _per_seed(rows: list[dict], last: int = 10) -> dict[str, dict[int, dict[str, float]]]:
    """learner -> seed -> {auc: mean score over all epochs, final: mean over the last ``last``, takeoff}.

    ``takeoff`` is the first epoch whose score is above 0 (the epoch count if never).
    """
    curves: dict[str, dict[int, dict[int, float]]] = {}
    for r in rows:
        curves.setdefault(r["learner"], {}).setdefault(int(r["seed"]), {})[int(r["epoch"])] = float(r["score"])
    out: dict[str, dict[int, dict[str, float]]] = {}
    for name, seeds in curves.items():
        for seed, by_epoch in seeds.items():
            scores = np.array([by_epoch[e] for e in sorted(by_epoch)])
            above = np.flatnonzero(scores > 0)
            out.setdefault(name, {})[seed] = {
                "auc": float(scores.mean()),
                "final": float(scores[-last:].mean()),
                "takeoff": float(above[0] if len(above) else len(scores)),
            }
    return out


def permutation_p_value(a: np.ndarray, b: np.ndarray, rounds: int = 100_000, seed: int = 0) -> float:
    """Two-sided p-value of the difference of means of ``a`` and ``b`` under random relabelling."""
    rng = np.random.default_rng(seed)
    pooled = np.concatenate([a, b])
    observed = abs(a.mean() - b.mean())
    perms = rng.permuted(np.tile(pooled, (rounds, 1)), axis=1)
    diffs = np.abs(perms[:, : len(a)].mean(axis=1) - perms[:, len(a) :].mean(axis=1))
    return float((np.sum(diffs >= observed - 1e-12) + 1) / (rounds + 1))


def agreement(paths: list[Path]) -> None:
    """Pool every flat-vs-SB3 curve file, compare per-seed statistics, write a Markdown table and a figure."""
    rows: list[dict] = []
    for path in paths:
        with open(path) as f:
            rows += list(csv.DictReader(f))
    stats = _per_seed(rows)
    ours, sb3 = stats["flat_dqn"], stats["sb3_dqn"]
    lines = [
        "# Our flat DQN vs SB3's DQN on flat Catch 24x24: do the curves agree within seed noise?",
        "",
        f"Files: {', '.join(p.name for p in paths)}. Same network, hyper-parameters and evaluation protocol",
        "(1000 training steps then 1000 evaluation steps at epsilon 0.05 per epoch), 60 epochs;",
        f"seeds {sorted(ours)} for ours, {sorted(sb3)} for SB3 (the seeds do not pair up: the two",
        "learners draw their random numbers differently). Per seed: `auc` = mean score over the 60",
        "epochs, `final` = mean over the last 10, `takeoff` = first epoch with a score above 0.",
        "p = two-sided permutation test of the difference of the means over seeds (100k relabellings).",
        "",
        "| statistic | ours: mean +- s.d. over seeds | SB3: mean +- s.d. | difference | p |",
        "|---|---|---|---|---|",
    ]
    for key in ("auc", "final", "takeoff"):
        a = np.array([v[key] for v in ours.values()])
        b = np.array([v[key] for v in sb3.values()])
        lines.append(
            f"| {key} | {a.mean():.3f} +- {a.std(ddof=1):.3f} | {b.mean():.3f} +- {b.std(ddof=1):.3f} "
            f"| {a.mean() - b.mean():+.3f} | {permutation_p_value(a, b):.3f} |"
        )
    lines += ["", "| seed | ours auc / final / takeoff | SB3 auc / final / takeoff |", "|---|---|---|"]
    for seed in sorted(set(ours) | set(sb3)):
        cell = lambda v: f"{v['auc']:.2f} / {v['final']:.2f} / {v['takeoff']:.0f}" if v else "-"  # noqa: E731
        lines.append(f"| {seed} | {cell(ours.get(seed))} | {cell(sb3.get(seed))} |")
    out = RESULTS / "flat_dqn_vs_sb3_catch24_agreement.md"
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    pooled = RESULTS / "flat_dqn_vs_sb3_catch24_all.csv"
    _write_csv(pooled, rows)
    plot(pooled, f"Flat Catch 24x24: our DQN vs SB3's ({len(ours)} + {len(sb3)} seeds)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--part", choices=["speed", "curves", "soc", "all", "plot", "agreement"], default="all")
    parser.add_argument("--epochs", type=int, default=60)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--speed-steps", type=int, default=10_000)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--suffix", default="", help="appended to the curve files' names, e.g. _seeds345")
    args = parser.parse_args()
    parts = ["speed", "curves", "soc"] if args.part == "all" else [args.part]
    curves_csv = RESULTS / f"flat_dqn_vs_sb3_catch24{args.suffix}.csv"
    soc_csv = RESULTS / f"soc_vs_flat_catch24{args.suffix}.csv"
    if "speed" in parts:
        # one at a time: a speed measurement must have the machine to itself
        rows = [run_speed(which, args.speed_steps) for which in ("flat_dqn", "sb3_dqn", "flat_dqn", "sb3_dqn")]
        for row in rows:
            print(row)
        _write_csv(RESULTS / "dqn_speed_catch24.csv", rows)
    runs = []
    if "curves" in parts:
        runs += [(name, seed) for name in ("flat_dqn", "sb3_dqn") for seed in args.seeds]
    if "soc" in parts:
        runs += [("soc_dqn", seed) for seed in args.seeds]
    if runs:
        with ProcessPoolExecutor(args.workers) as pool:
            names, seeds = zip(*runs, strict=True)
            results = dict(zip(runs, pool.map(run_curve, names, seeds, [args.epochs] * len(runs)), strict=True))
        for (name, seed), rows in results.items():
            final = np.mean([r["score"] for r in rows[-5:]])
            print(f"{name} seed {seed}: mean of the last 5 epochs {final:.2f}, {rows[-1]['wall_s']:.0f} s")
        if "curves" in parts:
            _write_csv(curves_csv, [r for (n, _), rows in results.items() if n != "soc_dqn" for r in rows])
        if "soc" in parts:
            flat = [r for (n, _), rows in results.items() if n == "flat_dqn" for r in rows]
            if not flat and curves_csv.exists():
                with open(curves_csv) as f:
                    flat = [r for r in csv.DictReader(f) if r["learner"] == "flat_dqn"]
            _write_csv(soc_csv, [r for (n, _), rows in results.items() if n == "soc_dqn" for r in rows] + flat)
    if args.part == "agreement":
        agreement(sorted(p for p in RESULTS.glob("flat_dqn_vs_sb3_catch24*.csv") if not p.stem.endswith("_all")))
        return
    if "curves" in parts or (args.part == "plot" and curves_csv.exists()):
        plot(curves_csv, "Flat Catch 24x24: our DQN vs SB3's, same network and settings")
    if "soc" in parts or (args.part == "plot" and soc_csv.exists()):
        plot(soc_csv, "Catch 24x24: SoC (high + low DQN) vs flat DQN")


if __name__ == "__main__":
    main()
