"""``soc-bench speed``: steps/s of our envs and learners, each against a reference timed in the same run.

Every case times *ours* and its *reference* alternately (ours, reference, ours,
reference) and keeps the best of each, so both see the same machine load; the
``ratio`` is ours / reference (above 1: ours is faster). Rates are steps per second of
**CPU time** of the measuring process (``time.process_time``): on a shared machine that
is the clock that other jobs disturb least (wall-clock rates are kept in ``wall``).

Each case runs in a fresh subprocess (``python -m baselines.bench.speed --case NAME``)
unless ``--in-process`` (implied by ``--quick``), and ``peak_mem_mb`` is that process's
peak resident set size (``resource.getrusage(RUSAGE_SELF).ru_maxrss``) read right after
*ours* was first timed, before the reference ran: imports, setup and the run itself.
In-process, it is the peak of the whole benchmark so far (monotone, so an upper bound).
Every case pins glibc's malloc thresholds first (:func:`_steady_allocator`), so that ours
and the reference allocate from the same steady heap.

Cases (see ``docs/speed.md`` for the table and what each target means):

- ``pz_*``: our PettingZoo parallel envs with random actions against a bare
  ``ParallelEnv`` of the same game (:mod:`baselines.bench.speed_refs`), env steps and
  agent steps (``bsuite`` 's Catch too when it is installed);
- ``vector_*``: our vector envs at several B against the simplest numpy loop, and Catch
  against the memory-write bandwidth of a ``B * N * N`` byte buffer measured in the run;
- ``soc_tabular_*``: SoC tabular Q-learning on Pac-Boy against the same games played at
  random without learning;
- ``dqn_*``: our DQN against SB3's DQN (same network, hyper-parameters and env; epsilon
  fixed at 0.01 for both so that nearly every step runs the network) after
  ``learning_starts``, at learning frequency 4 and 1 (and on Catch 84 at 4); ``soc_dqn``
  against ``flat_dqn`` with the same settings; a greedy act through numpy against the same
  network through torch (acts per second: 1e6 / rate is the act's us); and
  ``flat_dqn_seeds`` at S = 5 against S = 1 (env steps of all seeds together).
"""

from __future__ import annotations

import argparse
import json
import re
import resource
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.bench import speed_refs

Timed = Callable[[int], int]
"""Runs a chunk of work of the given size and returns the steps it made."""


@dataclass(frozen=True)
class Case:
    """One line of the table: ours and the reference, each built lazily (imports included).

    Attributes:
        name: the result's name.
        reference: what the reference is, in words.
        build: ``quick -> (ours, reference)`` two :data:`Timed` callables.
        chunk: work per call of ours and of the reference (full run, quick run).
        unit: what a step counts ("env steps", "agent steps", ...).
    """

    name: str
    reference: str
    build: Callable[[bool], tuple[Timed, Timed]]
    chunk: tuple[tuple[int, int], tuple[int, int]]
    unit: str = "env steps"


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # KiB on Linux


def _rate(work: Timed, chunk: int, seconds: float) -> tuple[float, float]:
    """(steps per CPU second, steps per wall second) of repeated ``work(chunk)`` over about ``seconds``."""
    steps, cpu0, wall0 = 0, time.process_time(), time.perf_counter()
    while True:
        steps += work(chunk)
        cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
        if wall >= seconds:
            return steps / max(cpu, 1e-9), steps / wall


# -- the games through PettingZoo ---------------------------------------------------------------
def _parallel_loop(env: Any, agent_steps: bool) -> Timed:
    """Random actions for the live agents; reset when the episode ends."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)

    width = len(env.possible_agents)

    def run(steps: int) -> int:
        # the actions of the whole chunk drawn at once (3 legal actions for both games' agents),
        # so the loop costs ours and the reference the same small, fixed overhead per step
        counted = 0
        for draws in rng.integers(0, 3, (steps, width)).tolist():
            agents = env.agents
            env.step(dict(zip(agents, draws, strict=False)))  # draws has a column per possible agent
            counted += len(agents) if agent_steps else 1
            if not env.agents:
                env.reset()
        return counted

    return run


def _pz_catch(size: int, agent_steps: bool) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs import catch_v0

        ours = _parallel_loop(catch_v0.parallel_env(size=size), agent_steps)
        return ours, _parallel_loop(speed_refs.MiniCatchParallel(size=size), agent_steps)

    return build


def _pz_pac_boy(agent_steps: bool) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs import pac_boy_v0

        ours = _parallel_loop(pac_boy_v0.parallel_env(), agent_steps)
        return ours, _parallel_loop(speed_refs.MiniPacBoyParallel(), agent_steps)

    return build


def _bsuite_catch(size: int) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from bsuite.environments import catch  # optional: the case is skipped without it

        from soc_envs import catch_v0

        env = catch.Catch(rows=size, columns=size, seed=0)
        rng = np.random.default_rng(0)

        def reference(steps: int) -> int:
            for a in rng.integers(0, 3, steps).tolist():
                if env.step(a).last():
                    env.reset()
            return steps

        env.reset()
        return _parallel_loop(catch_v0.parallel_env(size=size), False), reference

    return build


# -- vector envs ----------------------------------------------------------------------------------
def _vector_catch(
    num_envs: int, size: int, copy: bool = True, backend: str = "auto"
) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs.vector import CatchVectorEnv

        env = CatchVectorEnv(num_envs, size=size, copy=copy, backend=backend)
        env.reset(seed=0)
        actions = np.random.default_rng(0).integers(0, 3, (64, 2, num_envs))

        def ours(steps: int) -> int:
            for t in range(steps):
                env.step({"high_0": actions[t % 64, 0], "low_0": actions[t % 64, 1]})
            return steps * num_envs

        return ours, lambda steps: speed_refs.numpy_catch_steps(num_envs, size, steps)

    return build


def _vector_catch_bandwidth(num_envs: int, size: int) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        ours, _ = _vector_catch(num_envs, size, copy=False)(quick)  # in place: what a fill() competes with
        screen = num_envs * size * size

        def limit(steps: int) -> int:
            # pretend-steps at the measured write bandwidth: what rewriting every screen would allow
            seconds = 0.02 if quick else 0.2
            start = time.process_time()
            rate = speed_refs.write_bandwidth(screen, seconds) / (size * size)
            spent = time.process_time() - start
            return int(rate * spent)

        return ours, limit

    return build


def _vector_pac_boy(num_envs: int, backend: str = "auto") -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from soc_envs.vector import PacBoyVectorEnv

        env = PacBoyVectorEnv(num_envs, backend=backend)
        env.reset(seed=0)
        votes = np.random.default_rng(0).integers(0, 4, (64, num_envs, 77))

        def ours(steps: int) -> int:
            for t in range(steps):
                env.step(votes[t % 64])
            return steps * num_envs

        return ours, lambda steps: speed_refs.numpy_pac_boy_steps(num_envs, steps)

    return build


# -- learners -------------------------------------------------------------------------------------
def _soc_tabular(num_envs: int, backend: str = "auto") -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        from baselines.tabular.soc_pac_boy import SoCTabularPacBoy
        from soc_envs.core.rng import BatchUniforms

        learner = SoCTabularPacBoy(seed=0, num_envs=num_envs, backend=backend)
        envs = learner._games([np.random.default_rng([1, i]) for i in range(num_envs)])
        pick = BatchUniforms([np.random.default_rng([2, i]) for i in range(num_envs)])
        four = np.full(num_envs, 4)

        def ours(steps: int) -> int:
            learner.train(steps * num_envs)
            return steps * num_envs

        def reference(steps: int) -> int:
            for _ in range(steps):
                envs.step(pick.choice(four))
            return steps * num_envs

        return ours, reference

    return build


def _dqn_config(quick: bool, train_freq: int) -> Any:
    from baselines.dqn.agent import DQNConfig

    # epsilon 0.01 throughout, for ours and SB3: every measured step is the steady state
    starts = 64 if quick else 1000
    return DQNConfig(
        train_freq=train_freq, learning_starts=starts, epsilon_initial=0.01, epsilon_final=0.01, epsilon_anneal_steps=0
    )


def _sb3(config: Any, size: int) -> Timed:
    from baselines.common.threads import use_one_thread

    use_one_thread()
    model = speed_refs.make_sb3_dqn(config, size, seed=0)
    model.learn(config.learning_starts + 8)

    def run(steps: int) -> int:
        model.learn(steps, reset_num_timesteps=False)
        return steps

    return run


def _ours_dqn(kind: str, config: Any, size: int, num_seeds: int = 1) -> Timed:
    from baselines.common.threads import use_one_thread

    use_one_thread()
    if kind == "flat_dqn":
        from baselines.dqn.catch import FlatDQNCatch

        learner: Any = FlatDQNCatch(size=size, seed=0, config=config)
    elif kind == "soc_dqn":
        from baselines.dqn.catch import SoCDQNCatch

        # both agents at the steady state (one config: the high agent's clock counts env steps)
        learner = SoCDQNCatch(size=size, seed=0, config=config)
    else:
        from baselines.dqn.stacked.learner import FlatDQNCatchSeeds

        learner = FlatDQNCatchSeeds(size=size, seed=0, num_seeds=num_seeds, config=config)
    learner.train(config.learning_starts + 8)

    def run(steps: int) -> int:
        learner.train(steps)
        return steps * num_seeds

    return run


def _soc_vs_flat(train_freq: int, size: int = 24) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        config = _dqn_config(quick, train_freq)
        return _ours_dqn("soc_dqn", config, size), _ours_dqn("flat_dqn", config, size)

    return build


def _greedy_acts(size: int) -> Callable[[bool], tuple[Timed, Timed]]:
    """Greedy acts of ``flat_dqn``'s online network on one observation: numpy (ours) vs torch."""

    def build(quick: bool) -> tuple[Timed, Timed]:
        import numpy as np
        import torch

        from baselines.common.threads import use_one_thread
        from baselines.dqn.catch import FlatDQNCatch

        use_one_thread()
        agent = FlatDQNCatch(size=size, seed=0).agent
        obs = (np.random.default_rng(0).random((1, 1, size, size)) < 0.01).astype(np.uint8)

        def ours(calls: int) -> int:
            for _ in range(calls):
                agent.greedy(obs)
            return calls

        def reference(calls: int) -> int:
            with torch.inference_mode():
                for _ in range(calls):
                    agent.online(torch.as_tensor(obs)).argmax(dim=1).numpy()
            return calls

        return ours, reference

    return build


def _dqn_vs_sb3(kind: str, train_freq: int, size: int = 24) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        config = _dqn_config(quick, train_freq)
        return _ours_dqn(kind, config, size), _sb3(config, size)

    return build


def _dqn_seeds(num_seeds: int, size: int = 24) -> Callable[[bool], tuple[Timed, Timed]]:
    def build(quick: bool) -> tuple[Timed, Timed]:
        config = _dqn_config(quick, 4)
        return _ours_dqn("seeds", config, size, num_seeds), _ours_dqn("seeds", config, size, 1)

    return build


def cases() -> list[Case]:
    """Every case of the benchmark, in table order."""
    mini_catch, mini_pac = "bare ParallelEnv of the same game", "bare ParallelEnv of the same game"
    out: list[Case] = []
    for size in (24, 84):
        for agent_steps in (False, True):
            unit = "agent steps" if agent_steps else "env steps"
            out.append(
                Case(f"pz_catch{size} ({unit})", mini_catch, _pz_catch(size, agent_steps), ((500, 50), (500, 50)), unit)
            )
        out.append(Case(f"pz_catch{size} vs bsuite", "bsuite Catch (dm_env)", _bsuite_catch(size), ((500, 50),) * 2))
    for agent_steps in (False, True):
        unit = "agent steps" if agent_steps else "env steps"
        out.append(Case(f"pz_pac_boy ({unit})", mini_pac, _pz_pac_boy(agent_steps), ((200, 20), (200, 20)), unit))
    for b in (64, 1024, 8192):
        out.append(Case(f"vector_catch24 B={b}", "numpy loop", _vector_catch(b, 24), ((50, 5), (50, 5))))
    for b in (1024, 8192):
        name = f"vector_catch24 B={b} copy=False"
        out.append(Case(name, "numpy loop", _vector_catch(b, 24, copy=False), ((50, 5), (50, 5))))
    # the numpy backend (the batched cores alone) next to the default one (numba when installed)
    for copy in (True, False):
        name = f"vector_catch24 B=1024 copy={copy} backend=numpy"
        out.append(Case(name, "numpy loop", _vector_catch(1024, 24, copy=copy, backend="numpy"), ((50, 5), (50, 5))))
    for b in (64, 1024):
        out.append(
            Case(
                f"vector_catch24 B={b} copy=False vs write bandwidth",
                f"fill() of {b}x24x24 bytes",
                _vector_catch_bandwidth(b, 24),
                ((50, 5), (1, 1)),
            )
        )
    out.append(Case("vector_catch84 B=64", "numpy loop", _vector_catch(64, 84), ((50, 5), (50, 5))))
    for b in (64, 1024):
        out.append(Case(f"vector_pac_boy B={b}", "numpy loop", _vector_pac_boy(b), ((20, 3), (20, 3))))
    name = "vector_pac_boy B=1024 backend=numpy"
    out.append(Case(name, "numpy loop", _vector_pac_boy(1024, backend="numpy"), ((20, 3), (20, 3))))
    for b in (1, 256):
        for backend in ("auto", "numpy"):
            name = f"soc_tabular_pac_boy B={b}" + ("" if backend == "auto" else " backend=numpy")
            chunks = ((200, 20), (200, 20))
            out.append(Case(name, "the same games, random play", _soc_tabular(b, backend), chunks))
    for freq in (4, 1):
        for kind in ("flat_dqn", "seeds"):
            label = "flat_dqn" if kind == "flat_dqn" else "flat_dqn_seeds S=1"
            chunk = (200, 16) if freq == 4 else (100, 8)
            name = f"dqn_catch24 {label} train_freq={freq}"
            out.append(Case(name, "SB3 DQN, same settings", _dqn_vs_sb3(kind, freq), (chunk,) * 2))
    out.append(Case("dqn_catch84 flat_dqn train_freq=4", "SB3 DQN, same settings", _dqn_vs_sb3("flat_dqn", 4, 84),
                    ((100, 16),) * 2))  # fmt: skip
    out.append(Case("dqn_catch24 soc_dqn train_freq=4", "flat_dqn, same settings", _soc_vs_flat(4), ((200, 16),) * 2))
    for size in (24, 84):
        name = f"dqn_catch{size} greedy act (numpy)"
        out.append(Case(name, "the same network through torch", _greedy_acts(size), ((200, 20),) * 2, "acts"))
    out.append(
        Case(
            "dqn_catch24 flat_dqn_seeds S=5 train_freq=4",
            "flat_dqn_seeds S=1",
            _dqn_seeds(5),
            ((200, 16), (200, 16)),
            "env steps, all seeds",
        )
    )
    # the integrations' rows live beside the integrations' code; imported here because they import this module
    from baselines.bench import speed_vector_apis, speed_views

    out += speed_views.cases()
    out += speed_vector_apis.cases()
    return out


# -- running --------------------------------------------------------------------------------------
def _steady_allocator() -> None:
    """Keep glibc from returning every large freed array to the OS (Linux only; a no-op elsewhere).

    Arrays above glibc's mmap threshold (128 KiB at start, raised adaptively) are fresh
    zeroed pages each time: a vector env that allocates its B x N x N observations every
    step paid 48k page faults per 200 steps at B = 1024 until the threshold adapted, and
    ran 3x slower in the first env of a process than in the next one. Pinning the
    thresholds (32 MiB, the most glibc allows; trim at 128 MiB) gives ours and every
    reference the same steady allocator.
    """
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 * 2**20)  # M_MMAP_THRESHOLD
        libc.mallopt(-1, 128 * 2**20)  # M_TRIM_THRESHOLD
    except (OSError, AttributeError):
        pass


def run_case(case: Case, seconds: float, quick: bool) -> dict[str, Any]:
    """Time ``case`` in this process: ours, reference, ours, reference; best rate of each."""
    _steady_allocator()
    ours, reference = case.build(quick)
    ours_chunk, ref_chunk = (c[1] if quick else c[0] for c in case.chunk)
    best, best_ref, wall, wall_ref = 0.0, 0.0, 0.0, 0.0
    peak = None
    for _ in range(2):
        rate, rate_wall = _rate(ours, ours_chunk, seconds / 4)
        best, wall = max(best, rate), max(wall, rate_wall)
        if peak is None:
            peak = _peak_mb()
        rate, rate_wall = _rate(reference, ref_chunk, seconds / 4)
        best_ref, wall_ref = max(best_ref, rate), max(wall_ref, rate_wall)
    return {
        "name": case.name,
        "steps_per_s": round(best, 1),
        "reference": case.reference,
        "reference_steps_per_s": round(best_ref, 1),
        "ratio": float(f"{best / best_ref:.4g}") if best_ref else None,
        "peak_mem_mb": round(peak or 0.0, 1),
        "unit": case.unit,
        "wall": {"steps_per_s": round(wall, 1), "reference_steps_per_s": round(wall_ref, 1)},
    }


def _in_subprocess(case: Case, seconds: float, quick: bool) -> dict[str, Any] | None:
    command = [sys.executable, "-m", "baselines.bench.speed", "--case", case.name, "--seconds", str(seconds)]
    if quick:
        command.append("--quick")
    done = subprocess.run(command, capture_output=True, text=True, timeout=600 + 20 * seconds)
    if done.returncode != 0:
        if "ModuleNotFoundError" in done.stderr:
            return None
        raise RuntimeError(f"case {case.name!r} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(seconds: float, quick: bool, only: str | None, in_process: bool) -> dict[str, Any]:
    """Every case matching the regular expression ``only`` (all: None): ``{"machine": ..., "results": [...]}``."""
    from baselines.bench.machine import machine, versions
    from soc_envs.kernels import resolve_backend

    selected = [c for c in cases() if only is None or re.search(only, c.name)]
    results, skipped = [], []
    for case in selected:
        if in_process:
            try:
                result = run_case(case, seconds, quick)
            except ModuleNotFoundError:
                result = None
        else:
            result = _in_subprocess(case, seconds, quick)
        if result is None:
            skipped.append(case.name)  # an optional reference (bsuite) is not installed
        else:
            results.append(result)
    info = {
        **machine(),
        "load_average": list(_load_average()),
        "versions": versions(),
        "backend": resolve_backend("auto"),  # what the cases without "backend=" in their name ran
        "seconds_per_case": seconds,
        "quick": quick,
        "isolated": not in_process,
        "skipped": skipped,
        "clock": "process_time (CPU seconds of the measuring process)",
    }
    return {"machine": info, "results": results}


def _load_average() -> tuple[float, float, float]:
    try:
        import os

        return os.getloadavg()
    except OSError:
        return (float("nan"),) * 3


def table(report: dict[str, Any]) -> str:
    """The results as a Markdown table."""
    lines = [
        "| case | ours (steps/s) | reference | reference (steps/s) | ratio | peak MB |",
        "|---|---:|---|---:|---:|---:|",
    ]
    for r in report["results"]:
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(
            f"| {r['name']} | {r['steps_per_s']:,.0f} | {r['reference']} | {r['reference_steps_per_s']:,.0f} "
            f"| {ratio} | {r['peak_mem_mb']:.0f} |"
        )
    m = report["machine"]
    load = ", ".join(f"{x:.1f}" for x in m["load_average"])
    lines.append(f"\n{m['cpu']}, {m['cores']} cores; load average {load}; {m['clock']}")
    if m["skipped"]:
        lines.append(f"skipped (optional package missing): {', '.join(m['skipped'])}")
    return "\n".join(lines)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``soc-bench speed``."""
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument("--quick", action="store_true", help="a smoke run: tiny chunks, 0.05 s per case, in-process")
    parser.add_argument("--seconds", type=float, default=None, help="seconds per case (default 4; --quick: 0.05)")
    parser.add_argument("--only", default=None, help="run only the cases whose name matches this regular expression")
    parser.add_argument("--in-process", action="store_true", help="no subprocess per case (peak memory: cumulative)")


def main_speed(args: argparse.Namespace) -> int:
    """Run ``soc-bench speed`` with parsed ``args``; prints the table or the JSON object."""
    seconds = args.seconds if args.seconds is not None else (0.05 if args.quick else 4.0)
    if seconds <= 0:
        raise ValueError(f"--seconds must be > 0, got {seconds}")
    report = run(seconds, args.quick, args.only, args.in_process or args.quick)
    print(json.dumps(report) if args.json else table(report))
    return 0


def _child(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="python -m baselines.bench.speed")
    parser.add_argument("--case", required=True)
    parser.add_argument("--seconds", type=float, required=True)
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args(argv)
    case = {c.name: c for c in cases()}.get(args.case)
    if case is None:
        raise SystemExit(f"unknown case {args.case!r}")
    print(json.dumps(run_case(case, args.seconds, args.quick)))
    return 0


if __name__ == "__main__":
    sys.exit(_child(sys.argv[1:]))
