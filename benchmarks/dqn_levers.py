"""DQN speed levers on the CPU, one at a time, each against the current code in the same process.

The "DQN at the CPU floor" issue lists levers to measure before any is adopted. This script
builds ``flat_dqn`` (:class:`baselines.dqn.catch.FlatDQNCatch`) on Catch 24 and 84 at the
steady state of a long run (epsilon at its final 0.01 from the first step, learning
started after 1000 steps, the paper's other settings: learning frequency 4, batch 32), warms
it up, and then, for each lever, times the same three things with the lever off and on,
round-robin (off, on, off, on, ...) so that drift on the machine hits both alike:

- ``train``: env steps per second of ``learner.train(T)`` (acting, the env, replay, updates);
- ``update``: ms per ``agent.update()`` (sample a minibatch, online + target forward,
  backward, RMSprop step);
- ``act``: us per ``agent.greedy(obs[None])`` (one observation, the acting path).

Levers (each a context manager that puts the learner back as it was):

- ``flush_denormal``: ``torch.set_flush_denormal(True)`` (denormal square averages make
  RMSprop's ``sqrt`` slow; other float bits once a value would be denormal);
- ``no_onednn``: ``torch.backends.mkldnn.flags(enabled=False)``: torch's native
  im2col + GEMM convolution instead of oneDNN's (other summation order);
- ``channels_last``: both networks in ``torch.channels_last`` memory format;
- ``numpy_act``: the greedy action through a numpy forward pass that reads the online
  network's live weights (views of the torch tensors, no copy), checked against torch
  before timing (Q-values to 1e-5; other summation order, so other bits);
- ``preallocated_act``: the greedy action from a preallocated input tensor filled with
  ``copy_`` under ``inference_mode`` (no new tensor per call; same bits).

**SB3's DQN-clipped on Pac-Boy** (``--sb3``; learning frequency 1, the paper's Pac-Boy
column, epsilon at its final 0.1, learning started after 1000 steps): train steps/s of
SB3's own loop under the settings SB3 allows without changing its algorithm: 2 torch
threads instead of 1, ``flush_denormal``, ``no_onednn``. (``optimize_memory_usage`` is not
among them: SB3 refuses it with ``handle_timeout_termination``, and without that a
truncated Pac-Boy episode, at 300 steps, would be learned as a termination: another
algorithm.)

Then a breakdown of one training step of the current code (``profile``): the mean time of
``act``, ``env.step``, ``observe`` without the update, and the update per step (one in
``train_freq``), from the same number of steps, so a target not met can be explained.

Each number: the median over ``--repeats`` of a fixed number of calls, wall clock
(``time.perf_counter``), one torch thread. Run it on a quiet machine; the ratios are the
result, the absolute numbers depend on the CPU model (recorded)::

    python benchmarks/dqn_levers.py --sb3 --json docs/results/dqn_levers.json   # ~4-6 min
    python benchmarks/dqn_levers.py --quick                                # smoke, seconds
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch
from numpy.lib.stride_tricks import sliding_window_view

from baselines.bench.machine import machine, versions
from baselines.dqn.agent import DQNConfig, Transition
from baselines.dqn.catch import FlatDQNCatch
from baselines.dqn.networks import PaperQNetwork

STEADY = {"epsilon_initial": 0.01, "epsilon_final": 0.01, "epsilon_anneal_steps": 0, "learning_starts": 1_000}
"""Final exploration from the first step and an early learning start: the costly steady state."""


# -- the numpy forward pass ----------------------------------------------------------------------
class NumpyGreedy:
    """``agent.greedy`` through numpy: ``obs[1, 1, N, N]`` -> ``int64[1]``, reading the network's live weights.

    The arrays are views of the torch parameters (``Tensor.numpy()`` shares memory), so
    the in-place RMSprop steps are seen without copying; the patches are laid out in torch's
    weight order, so no weight is copied either.
    """

    def __init__(self, network: PaperQNetwork, size: int) -> None:
        conv1, conv2 = network.trunk.convs[0], network.trunk.convs[2]
        self.k1, self.s1, self.p1 = conv1.kernel_size[0], conv1.stride[0], conv1.padding[0]
        self.k2, self.s2 = conv2.kernel_size[0], conv2.stride[0]
        if conv2.padding[0] != 0:
            raise ValueError("NumpyGreedy assumes an unpadded conv2 (every Catch net has one)")
        weight = [p.detach().numpy() for p in network.parameters()]
        self.w1, self.b1, self.w2, self.b2, self.wd, self.bd, self.wh, self.bh = weight
        self.size = size
        self.padded = np.zeros((size + 2 * self.p1,) * 2, np.float32)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """``float32[num_actions]`` for one observation ``[1, 1, N, N]``."""
        p, n = self.p1, self.size
        self.padded[p : p + n, p : p + n] = obs[0, 0]
        patches = sliding_window_view(self.padded, (self.k1, self.k1))[:: self.s1, :: self.s1]
        side1 = patches.shape[0]
        h1 = patches.reshape(side1 * side1, -1) @ self.w1.reshape(len(self.b1), -1).T + self.b1
        np.maximum(h1, 0, out=h1)
        # windows over the two spatial axes come out [o, o, 16, k, k]: torch's (in, kh, kw) weight order
        windows = sliding_window_view(h1.reshape(side1, side1, -1), (self.k2, self.k2), axis=(0, 1))
        windows = windows[:: self.s2, :: self.s2]
        side2 = windows.shape[0]
        h2 = windows.reshape(side2 * side2, -1) @ self.w2.reshape(len(self.b2), -1).T + self.b2  # [o*o, 32]
        np.maximum(h2, 0, out=h2)
        h3 = self.wd @ h2.T.reshape(-1) + self.bd  # torch flattens channel-major
        np.maximum(h3, 0, out=h3)
        return self.wh @ h3 + self.bh

    def __call__(self, obs_batch: np.ndarray) -> np.ndarray:
        """``int64[B]``: the first argmax of each observation's Q-values, as ``DQNAgent.greedy``."""
        return np.array([np.argmax(self.q_values(obs_batch[i : i + 1])) for i in range(len(obs_batch))], np.int64)


class PreallocatedGreedy:
    """``agent.greedy`` from one preallocated uint8 input tensor (``copy_`` per call, same bits)."""

    def __init__(self, network: torch.nn.Module, obs_shape: tuple[int, ...]) -> None:
        self.network = network
        self.input = torch.zeros((1, *obs_shape), dtype=torch.uint8)

    def __call__(self, obs_batch: np.ndarray) -> np.ndarray:
        """``int64[1]``: the greedy action for ``obs[1, ...]``."""
        with torch.inference_mode():
            self.input.copy_(torch.from_numpy(obs_batch))
            return self.network(self.input).argmax(dim=1).numpy()


# -- levers ------------------------------------------------------------------------------------
@contextmanager
def _flush_denormal(learner: FlatDQNCatch) -> Iterator[None]:
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


@contextmanager
def _no_onednn(learner: FlatDQNCatch) -> Iterator[None]:
    with torch.backends.mkldnn.flags(enabled=False):
        yield


@contextmanager
def _channels_last(learner: FlatDQNCatch) -> Iterator[None]:
    agent = learner.agent
    agent.online.to(memory_format=torch.channels_last)
    agent.target.to(memory_format=torch.channels_last)
    try:
        yield
    finally:
        agent.online.to(memory_format=torch.contiguous_format)
        agent.target.to(memory_format=torch.contiguous_format)


@contextmanager
def _replace_greedy(learner: FlatDQNCatch, greedy: Callable[[np.ndarray], np.ndarray]) -> Iterator[None]:
    learner.agent.greedy = greedy  # an instance attribute shadows the method
    try:
        yield
    finally:
        del learner.agent.greedy


def _numpy_act(learner: FlatDQNCatch) -> Any:
    return _replace_greedy(learner, NumpyGreedy(learner.agent.online, learner.catch.size))


def _preallocated_act(learner: FlatDQNCatch) -> Any:
    return _replace_greedy(learner, PreallocatedGreedy(learner.agent.online, learner.env.observation_space.shape))


LEVERS: dict[str, Callable[[FlatDQNCatch], Any]] = {
    "flush_denormal": _flush_denormal,
    "no_onednn": _no_onednn,
    "channels_last": _channels_last,
    "numpy_act": _numpy_act,
    "preallocated_act": _preallocated_act,
}


@contextmanager
def _two_threads(learner: Any) -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


SB3_LEVERS: dict[str, Callable[[Any], Any]] = {
    "two_threads": _two_threads,
    "flush_denormal": _flush_denormal,
    "no_onednn": _no_onednn,
}
SB3_STEADY = {"epsilon_initial": 0.1, "epsilon_final": 0.1, "epsilon_anneal_steps": 1, "learning_starts": 1_000}
"""SB3 DQN-clipped on Pac-Boy at its steady state (the paper's final epsilon 0.1)."""


# -- measurement -------------------------------------------------------------------------------
def steady_learner(size: int, seed: int = 0) -> FlatDQNCatch:
    """``flat_dqn`` on Catch ``size`` at the steady state, past its learning start."""
    learner = FlatDQNCatch(seed=seed, size=size, config=DQNConfig(**STEADY))
    learner.train(STEADY["learning_starts"] + 500)
    return learner


def check_numpy_forward(learner: FlatDQNCatch, samples: int = 32) -> float:
    """The largest |Q_numpy - Q_torch| over replayed observations; ValueError above 1e-5."""
    forward = NumpyGreedy(learner.agent.online, learner.catch.size)
    obs = learner.agent.buffer.obs[:samples]
    with torch.inference_mode():
        expected = learner.agent.online(torch.from_numpy(obs)).numpy()
    got = np.stack([forward.q_values(obs[i : i + 1]) for i in range(len(obs))])
    error = float(np.abs(got - expected).max())
    if error > 1e-5:
        raise ValueError(f"the numpy forward differs from torch by {error:.2e}")
    return error


def _timed(call: Callable[[], Any], count: int) -> float:
    start = time.perf_counter()
    for _ in range(count):
        call()
    return (time.perf_counter() - start) / count


def measure_lever(learner: FlatDQNCatch, lever: str, repeats: int, train_steps: int, calls: int) -> dict[str, Any]:
    """Median train steps/s, update ms and act us with ``lever`` off and on, round-robin."""
    obs = learner._obs[None]
    samples: dict[str, dict[bool, list[float]]] = {k: {False: [], True: []} for k in ("train", "update", "act")}
    for _ in range(repeats):
        for on in (False, True):
            with LEVERS[lever](learner) if on else _nothing():
                samples["train"][on].append(train_steps / _timed(lambda: learner.train(train_steps), 1))
                samples["update"][on].append(1e3 * _timed(learner.agent.update, calls))
                samples["act"][on].append(1e6 * _timed(lambda: learner.agent.greedy(obs), 5 * calls))
    out: dict[str, Any] = {"lever": lever}
    for key, unit in (("train", "steps_per_s"), ("update", "ms"), ("act", "us")):
        off, on = statistics.median(samples[key][False]), statistics.median(samples[key][True])
        # a ratio above 1 is the lever being faster, for rates and for times alike
        out[key] = {f"off_{unit}": off, f"on_{unit}": on, "speedup": on / off if key == "train" else off / on}
    return out


@contextmanager
def _nothing() -> Iterator[None]:
    yield


def measure_sb3(repeats: int, train_steps: int) -> list[dict[str, Any]]:
    """SB3 DQN-clipped on Pac-Boy: median train steps/s with each of :data:`SB3_LEVERS` off and on."""
    from baselines.sb3.dqn import SB3DQNLearner

    learner = SB3DQNLearner("dqn_clipped", env="pac_boy", seed=0, **SB3_STEADY)
    learner.train(SB3_STEADY["learning_starts"] + 200)
    rows = []
    for name, lever in SB3_LEVERS.items():
        rates: dict[bool, list[float]] = {False: [], True: []}
        for _ in range(repeats):
            for on in (False, True):
                with lever(learner) if on else _nothing():
                    rates[on].append(train_steps / _timed(lambda: learner.train(train_steps), 1))
        off, on = statistics.median(rates[False]), statistics.median(rates[True])
        rows.append({"lever": name, "train": {"off_steps_per_s": off, "on_steps_per_s": on, "speedup": on / off}})
    return rows


def profile_step(learner: FlatDQNCatch, steps: int) -> dict[str, float]:
    """Mean us per env step of each part of ``FlatDQNCatch.train``'s loop (the current code)."""
    env, agent, rng, gamma = learner.env, learner.agent, learner.explore_rngs["flat"], learner.config.gamma
    parts = {"act": 0.0, "env_step": 0.0, "observe_store": 0.0, "updates": 0.0}
    obs = learner._obs
    clock = time.perf_counter
    for _ in range(steps):
        t0 = clock()
        action = int(agent.act(obs[None], agent.training_epsilon(), rng)[0])
        t1 = clock()
        next_obs, reward, terminated, truncated, _ = env.step(action)
        t2 = clock()
        due = agent.steps + 1 > agent.config.learning_starts and (agent.steps + 1) % agent.config.train_freq == 0
        agent.observe(Transition(obs, action, reward, 0.0 if terminated else gamma, next_obs))
        t3 = clock()
        parts["act"] += t1 - t0
        parts["env_step"] += t2 - t1
        parts["updates" if due else "observe_store"] += t3 - t2
        obs = env.reset()[0] if terminated or truncated else next_obs
    learner._obs = obs
    return {k: 1e6 * v / steps for k, v in parts.items()}


def main(argv: list[str] | None = None) -> int:
    """Measure the levers and print (and with ``--json`` write) the results; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="24,84", help="Catch sizes, comma-separated")
    parser.add_argument("--only", default=None, help="levers, comma-separated (default: all)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--train-steps", type=int, default=800, help="env steps per train() timing")
    parser.add_argument("--calls", type=int, default=40, help="updates per update timing (acts: 5x)")
    parser.add_argument("--profile-steps", type=int, default=2000)
    parser.add_argument("--sb3", action="store_true", help="also SB3's DQN-clipped on Pac-Boy (about a minute)")
    parser.add_argument("--sb3-steps", type=int, default=200, help="env steps per SB3 train() timing")
    parser.add_argument("--quick", action="store_true", help="a smoke run: tiny counts, Catch 24 only")
    parser.add_argument("--json", default=None, help="write the results here")
    args = parser.parse_args(argv)
    if args.quick:
        args.sizes, args.repeats, args.train_steps, args.calls, args.profile_steps = "24", 1, 50, 2, 50
        args.sb3_steps = 20
    levers = list(LEVERS) if args.only is None else [name.strip() for name in args.only.split(",")]
    unknown = sorted(set(levers) - set(LEVERS))
    if unknown:
        parser.error(f"unknown lever(s) {unknown}; known: {sorted(LEVERS)}")
    torch.set_num_threads(1)
    report: dict[str, Any] = {"machine": machine(), "versions": versions(), "torch_threads": 1, "results": []}
    for size in (int(s) for s in args.sizes.split(",")):
        learner = steady_learner(size)
        case: dict[str, Any] = {"size": size, "numpy_forward_max_error": check_numpy_forward(learner)}
        case["profile_us_per_step"] = profile_step(learner, args.profile_steps)
        case["levers"] = [measure_lever(learner, name, args.repeats, args.train_steps, args.calls) for name in levers]
        report["results"].append(case)
        print(f"Catch {size}: profile (us per env step) " + ", ".join(
            f"{k} {v:.0f}" for k, v in case["profile_us_per_step"].items()
        ))  # fmt: skip
        for row in case["levers"]:
            print(
                f"  {row['lever']:17s} train x{row['train']['speedup']:.2f}  update x{row['update']['speedup']:.2f} "
                f"({row['update']['off_ms']:.2f} -> {row['update']['on_ms']:.2f} ms)  act x{row['act']['speedup']:.2f} "
                f"({row['act']['off_us']:.0f} -> {row['act']['on_us']:.0f} us)"
            )
    if args.sb3:
        report["sb3_pac_boy_dqn_clipped"] = measure_sb3(args.repeats, args.sb3_steps)
        for row in report["sb3_pac_boy_dqn_clipped"]:
            train = row["train"]
            print(
                f"SB3 DQN-clipped, Pac-Boy: {row['lever']:15s} {train['off_steps_per_s']:.0f} -> "
                f"{train['on_steps_per_s']:.0f} steps/s (x{train['speedup']:.2f})"
            )
    if args.json:
        with open(args.json, "w") as handle:
            json.dump(report, handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
