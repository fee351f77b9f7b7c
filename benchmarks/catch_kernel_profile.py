"""Where a step of the in-place Catch vector env goes, against the write limit it is measured by.

The "DQN at the CPU floor" issue asks the Catch 24 vector env (B=1024, ``copy=False``, numba)
to reach 0.4 of ``fill()`` (``soc-bench speed``'s write-bandwidth case) on both CPU models
these machines come with; on the AMD EPYC VM it was at 0.18. This script splits one
``env.step`` into its parts so the gap can be explained:

- ``step_kernel``: the time inside :func:`soc_envs.kernels.catch.step` (the game step and
  the incremental observation update of all B games);
- ``end_kernel``: the time inside :func:`soc_envs.kernels.catch.end_episodes` (the final
  observations of every game and the resets of the games that ended);
- ``python``: everything else of the call (checks, output arrays, the infos dict).

The kernels are timed by wrapping them (``time.perf_counter`` around each call, about
0.1 us of the total), in the same process as the plain env. Each kernel's call overhead
(argument unboxing, the same for any B) is measured on a B=1 env, so that
``per_game_ns`` is the compiled loop alone: ``(time at B - time at 1) / (B - 1)``.

``fill()`` is :func:`baselines.bench.speed_refs.write_bandwidth` on a ``B * N * N`` byte
buffer, as screens per second; ``ratio_to_fill`` is the plain env's steps per second over
it, the figure the issue's target is stated in. Every time is a median over ``--repeats``
(wall clock, one process). Run it on quiet cores::

    python benchmarks/catch_kernel_profile.py --json docs/results/catch_kernel_profile.json
    python benchmarks/catch_kernel_profile.py --quick     # smoke, about a second
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import types
from collections.abc import Callable
from typing import Any

import numpy as np

from baselines.bench import speed_refs
from baselines.bench.machine import machine
from soc_envs.vector import CatchVectorEnv

PARTS = ("step_kernel", "end_kernel", "python")


def build_env(num_envs: int, size: int) -> tuple[CatchVectorEnv, Callable[[int], None]]:
    """An in-place numba env of B games, reset, and ``run(steps)`` stepping it as ``soc-bench speed`` does."""
    env = CatchVectorEnv(num_envs, size=size, copy=False, backend="numba")
    env.reset(seed=0)
    actions = np.random.default_rng(0).integers(0, 3, (64, 2, num_envs))

    def run(steps: int) -> None:
        for t in range(steps):
            env.step({"high_0": actions[t % 64, 0], "low_0": actions[t % 64, 1]})

    return env, run


class _Timed:
    """A stand-in for the kernels module whose two step kernels add their wall time to ``spent``."""

    def __init__(self, kernels: types.ModuleType) -> None:
        self._kernels = kernels
        self.spent = {"step_kernel": 0.0, "end_kernel": 0.0}

    def __getattr__(self, name: str) -> Any:
        return getattr(self._kernels, name)

    def step(self, *args: Any) -> int:
        start = time.perf_counter()
        ended = self._kernels.step(*args)
        self.spent["step_kernel"] += time.perf_counter() - start
        return ended

    def end_episodes(self, *args: Any) -> None:
        start = time.perf_counter()
        self._kernels.end_episodes(*args)
        self.spent["end_kernel"] += time.perf_counter() - start


def breakdown(num_envs: int, size: int, steps: int, repeats: int) -> dict[str, Any]:
    """Per-step microseconds of the plain env and of each part (medians over ``repeats`` of ``steps`` steps).

    Returns:
        ``{"num_envs", "steps_per_s", "total_us", "step_kernel_us", "end_kernel_us", "python_us"}``;
        ``steps_per_s`` counts env steps (B per call) of the plain, unwrapped env.
    """
    env, run = build_env(num_envs, size)
    timed_env, timed_run = build_env(num_envs, size)
    timed = _Timed(timed_env._kernels)
    timed_env._kernels = timed
    run(steps)  # warm-up: compiled kernels, touched buffers
    timed_run(steps)
    plain, parts = [], {part: [] for part in PARTS}
    for _ in range(repeats):  # plain and wrapped alternate, so drift hits both
        start = time.perf_counter()
        run(steps)
        plain.append((time.perf_counter() - start) / steps)
        timed.spent = dict.fromkeys(timed.spent, 0.0)
        start = time.perf_counter()
        timed_run(steps)
        whole = (time.perf_counter() - start) / steps
        kernels = {name: spent / steps for name, spent in timed.spent.items()}
        for name, value in kernels.items():
            parts[name].append(value)
        parts["python"].append(whole - sum(kernels.values()))
    total = statistics.median(plain)
    out = {"num_envs": num_envs, "steps_per_s": num_envs / total, "total_us": total * 1e6}
    out.update({f"{part}_us": statistics.median(values) * 1e6 for part, values in parts.items()})
    return out


def profile(num_envs: int, size: int, steps: int, repeats: int, fill_seconds: float) -> dict[str, Any]:
    """The breakdown at B and at 1, the compiled loops' cost per game, and the ratio to ``fill()``."""
    at_b = breakdown(num_envs, size, steps, repeats)
    at_1 = breakdown(1, size, steps, repeats)
    per_game = {
        f"{part}_per_game_ns": (at_b[f"{part}_us"] - at_1[f"{part}_us"]) * 1e3 / (num_envs - 1)
        for part in ("step_kernel", "end_kernel")
    }
    fill = speed_refs.write_bandwidth(num_envs * size * size, fill_seconds) / (size * size)
    return {
        "size": size,
        "at_b": at_b,
        "at_1": at_1,
        **per_game,
        "fill_screens_per_s": fill,
        "fill_us_per_step": num_envs / fill * 1e6,
        "ratio_to_fill": at_b["steps_per_s"] / fill,
    }


def _table(result: dict[str, Any]) -> str:
    rows = ["| B | env steps/s | us per call | step kernel | end_episodes | Python |"]
    rows.append("|---:|---:|---:|---:|---:|---:|")
    for key in ("at_b", "at_1"):
        r = result[key]
        rows.append(
            f"| {r['num_envs']} | {r['steps_per_s']:,.0f} | {r['total_us']:.2f} | {r['step_kernel_us']:.2f} "
            f"| {r['end_kernel_us']:.2f} | {r['python_us']:.2f} |"
        )
    rows.append(
        f"\nper game: step kernel {result['step_kernel_per_game_ns']:.1f} ns, end_episodes "
        f"{result['end_kernel_per_game_ns']:.1f} ns; fill() {result['fill_screens_per_s']:,.0f} screens/s "
        f"({result['fill_us_per_step']:.2f} us for B screens); ratio to fill() {result['ratio_to_fill']:.3f}"
    )
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Parse ``argv``, profile, print the table, write ``--json``; returns the result."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--num-envs", type=int, default=1024)
    parser.add_argument("--size", type=int, default=24)
    parser.add_argument("--steps", type=int, default=2000, help="steps per timing")
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--quick", action="store_true", help="a smoke run: few steps, seconds")
    parser.add_argument("--json", help="write the result here")
    args = parser.parse_args(argv)
    if args.num_envs < 2:
        parser.error(f"--num-envs must be at least 2 (the per-game cost compares B with 1), got {args.num_envs}")
    steps, repeats, fill_seconds = (50, 3, 0.02) if args.quick else (args.steps, args.repeats, 0.5)
    result = {"machine": machine(), "steps": steps, "repeats": repeats}
    result.update(profile(args.num_envs, args.size, steps, repeats, fill_seconds))
    print(_table(result))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=1)
            f.write("\n")
    return result


if __name__ == "__main__":
    main()
