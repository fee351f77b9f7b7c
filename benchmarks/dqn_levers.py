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

Levers (each a context manager that puts the learner back as it was). Four levers are
now the learner's own code (acting in numpy and denormals flushed in the update since
commit 5cc5992's measurement: :mod:`baselines.dqn.numpy_forward`,
:mod:`baselines.dqn.denormals`; the clamped RMSprop and channels-last conv weights since
session 12: :mod:`baselines.common.rmsprop`, :class:`baselines.dqn.agent.DQNAgent`), so
their levers are the old code, measured against the new; a speed-up below 1 is the
adopted path being faster:

- ``torch_act``: the greedy action through torch (the old path, ``inference_mode``);
- ``keep_denormals``: the update without flushing denormals (the old path);
- ``torch_rmsprop``: torch's own RMSprop step instead of :mod:`baselines.common.rmsprop`'s
  (the old path; the same bits, a slower square root of the zeros among the square averages);
- ``no_onednn``: ``torch.backends.mkldnn.flags(enabled=False)``: torch's native
  im2col + GEMM convolution instead of oneDNN's (other summation order);
- ``contiguous_convs``: the conv weights (and their optimizer state) in torch's default
  contiguous layout instead of ``channels_last`` (the old path; other summation orders).

**SB3's DQN-clipped on Pac-Boy** (``--sb3``; learning frequency 1, the paper's Pac-Boy
column, epsilon at its final 0.1, learning started after 1000 steps): train steps/s of
SB3's own loop under the settings SB3 allows without changing its algorithm: 2 torch
threads instead of 1, ``flush_denormal``, ``no_onednn``, and ``torch_rmsprop`` (torch's own
RMSprop step instead of the bit-identical :mod:`baselines.common.rmsprop` one that our SB3
learners pass as SB3's ``optimizer_class``). (``optimize_memory_usage`` is not
among them: SB3 refuses it with ``handle_timeout_termination``, and without that a
truncated Pac-Boy episode, at 300 steps, would be learned as a termination: another
algorithm.)

**SoC on Catch 24** (``--soc``; ``soc_dqn`` at the same steady state): train steps/s and
the low agent's update (ms) with the lever ``torch_low_update`` off and on: the low agent's
update through torch (the old path) instead of :mod:`baselines.dqn.numpy_update` (since
session 13; other summation order, learning checked in
``docs/results/dqn_numpy_low_update_agreement.md``).

Then the measured arithmetic floor of an update (``update_floor``: every matrix product of
one batch-32 update, online and target forward and the online backward, timed alone in
torch and summed; :func:`gemm_floor_ms`), and a breakdown of one training step of the
current code (``profile``): the mean time of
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

import torch

from baselines.bench.machine import machine, versions
from baselines.common.threads import use_one_thread
from baselines.dqn.agent import DQNConfig
from baselines.dqn.catch import FlatDQNCatch
from baselines.dqn.numpy_forward import numpy_q_function

STEADY = {"epsilon_initial": 0.01, "epsilon_final": 0.01, "epsilon_anneal_steps": 0, "learning_starts": 1_000}
"""Final exploration from the first step and an early learning start: the costly steady state."""


# -- levers ------------------------------------------------------------------------------------
@contextmanager
def _numpy_path_off(agent: Any, attribute: str) -> Iterator[None]:
    """``agent.<attribute>`` (a numpy fast path) set to None for the block: the agent falls back to torch."""
    fast_path = getattr(agent, attribute)
    setattr(agent, attribute, None)
    try:
        yield
    finally:
        setattr(agent, attribute, fast_path)


def _torch_act(learner: FlatDQNCatch) -> Any:
    return _numpy_path_off(learner.agent, "_numpy_q")  # DQNAgent.greedy acts through torch


@contextmanager
def _keep_denormals(learner: FlatDQNCatch) -> Iterator[None]:
    agent = learner.agent
    agent.update = agent._update  # an instance attribute shadows the method: no flushing
    try:
        yield
    finally:
        del agent.update


@contextmanager
def _torch_rmsprop(learner: FlatDQNCatch) -> Iterator[None]:
    with _torch_rmsprop_step(learner.agent.optimizer):
        yield


@contextmanager
def _torch_rmsprop_step(optimizer: torch.optim.Optimizer) -> Iterator[None]:
    ours = type(optimizer)
    # baselines.common.rmsprop.RMSprop only overrides step(): the same object, state and
    # settings, stepped by torch's own code
    optimizer.__class__ = torch.optim.RMSprop
    try:
        yield
    finally:
        optimizer.__class__ = ours


@contextmanager
def _no_onednn(learner: FlatDQNCatch) -> Iterator[None]:
    with torch.backends.mkldnn.flags(enabled=False):
        yield


def _set_conv_layout(agent: Any, layout: torch.memory_format) -> None:
    """Both networks' conv weights, and the optimizer's state of them, in ``layout``; acting re-pointed."""
    agent.online.to(memory_format=layout)
    agent.target.to(memory_format=layout)
    for state in agent.optimizer.state.values():
        for key, value in state.items():
            if isinstance(value, torch.Tensor) and value.dim() == 4:
                state[key] = value.contiguous(memory_format=layout)
    agent.optimizer._scratch.clear()
    agent._numpy_q = numpy_q_function(agent.online)  # its views were of the replaced weights


@contextmanager
def _contiguous_convs(learner: FlatDQNCatch) -> Iterator[None]:
    agent = learner.agent
    _set_conv_layout(agent, torch.contiguous_format)
    try:
        yield
    finally:
        _set_conv_layout(agent, torch.channels_last)


LEVERS: dict[str, Callable[[FlatDQNCatch], Any]] = {
    "torch_act": _torch_act,
    "keep_denormals": _keep_denormals,
    "torch_rmsprop": _torch_rmsprop,
    "no_onednn": _no_onednn,
    "contiguous_convs": _contiguous_convs,
}


@contextmanager
def _two_threads(learner: Any) -> Iterator[None]:
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


@contextmanager
def _flush_denormal(learner: Any) -> Iterator[None]:
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


@contextmanager
def _sb3_torch_rmsprop(learner: Any) -> Iterator[None]:
    with _torch_rmsprop_step(learner.model.policy.optimizer):
        yield


SB3_LEVERS: dict[str, Callable[[Any], Any]] = {
    "two_threads": _two_threads,
    "flush_denormal": _flush_denormal,
    "no_onednn": _no_onednn,
    "torch_rmsprop": _sb3_torch_rmsprop,
}


def _torch_low_update(learner: Any) -> Any:
    return _numpy_path_off(learner.low, "_numpy_update")  # DQNAgent._update updates through torch


SOC_LEVERS: dict[str, Callable[[Any], Any]] = {"torch_low_update": _torch_low_update}

SB3_STEADY = {"epsilon_initial": 0.1, "epsilon_final": 0.1, "epsilon_anneal_steps": 1, "learning_starts": 1_000}
"""SB3 DQN-clipped on Pac-Boy at its steady state (the paper's final epsilon 0.1)."""


# -- measurement -------------------------------------------------------------------------------
def steady_learner(size: int, seed: int = 0) -> FlatDQNCatch:
    """``flat_dqn`` on Catch ``size`` at the steady state, past its learning start."""
    learner = FlatDQNCatch(seed=seed, size=size, config=DQNConfig(**STEADY))
    learner.train(STEADY["learning_starts"] + 500)
    return learner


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


def measure_soc(repeats: int, train_steps: int, calls: int) -> list[dict[str, Any]]:
    """``soc_dqn`` on Catch 24 at the steady state: train steps/s and low-agent update ms per lever."""
    from baselines.dqn.catch import SoCDQNCatch

    learner = SoCDQNCatch(seed=0, size=24, config=DQNConfig(**STEADY))
    learner.train(STEADY["learning_starts"] + 500)
    rows = []
    for name, lever in SOC_LEVERS.items():
        samples: dict[str, dict[bool, list[float]]] = {k: {False: [], True: []} for k in ("train", "low_update")}
        for _ in range(repeats):
            for on in (False, True):
                with lever(learner) if on else _nothing():
                    samples["train"][on].append(train_steps / _timed(lambda: learner.train(train_steps), 1))
                    samples["low_update"][on].append(1e3 * _timed(learner.low.update, calls))
        train_off, train_on = (statistics.median(samples["train"][on]) for on in (False, True))
        update_off, update_on = (statistics.median(samples["low_update"][on]) for on in (False, True))
        rows.append({
            "lever": name,
            "train": {"off_steps_per_s": train_off, "on_steps_per_s": train_on, "speedup": train_on / train_off},
            "low_update": {"off_ms": update_off, "on_ms": update_on, "speedup": update_off / update_on},
        })  # fmt: skip
    return rows


def profile_step(learner: FlatDQNCatch, steps: int) -> dict[str, float]:
    """Mean us per env step of each part of ``learner.train(steps)`` (the learner's own loop, instrumented).

    The env's ``step`` and ``reset`` (``env_step``), the agent's ``act`` (``act``), its
    ``update`` (``updates``) and the rest of its ``observe`` (``observe_store``: storing the
    transition, the clock) are timed by wrapping them for the call, so the loop timed is the
    one the learner runs; the wrappers cost about 0.1 us each of a step of about 1 ms.
    """
    parts = dict.fromkeys(("act", "env_step", "observe_store", "updates"), 0.0)
    clock = time.perf_counter

    def clocked(real: Callable[..., Any], part: str) -> Callable[..., Any]:
        def call(*args: Any, **kwargs: Any) -> Any:
            start = clock()
            try:
                return real(*args, **kwargs)
            finally:
                parts[part] += clock() - start

        return call

    env, agent = learner.env, learner.agent
    patches = [(env, "step", "env_step"), (env, "reset", "env_step"), (agent, "act", "act")]
    patches += [(agent, "observe", "observe_store"), (agent, "update", "updates")]
    saved = [(target, name, vars(target).get(name)) for target, name, _ in patches]
    for target, name, part in patches:
        setattr(target, name, clocked(getattr(target, name), part))
    try:
        learner.train(steps)
    finally:
        for target, name, previous in saved:  # the methods again (or what the instance held before)
            if previous is None:
                delattr(target, name)
            else:
                setattr(target, name, previous)
    parts["observe_store"] -= parts["updates"]  # observe's time includes the updates it ran
    return {k: 1e6 * v / steps for k, v in parts.items()}


def update_gemms(network: torch.nn.Module, batch: int) -> list[tuple[int, int, int]]:
    """The (m, k, n) matrix products of one DQN update of a :class:`PaperQNetwork`, im2col form.

    Online and target forward (conv1, conv2, dense, head: each ``[m, k] x [k, n]``), then the
    online backward: the weight gradient of every layer and the input gradient of every layer
    but the first (whose input needs none). Element-wise work, im2col copies and the optimizer
    are left out: this is the arithmetic a GEMM library must do at least.
    """
    from baselines.dqn.networks import conv_layers, conv_output_side

    trunk = network.trunk
    dense, head = trunk.dense[0], network.head
    layers = [  # (rows, inputs, outputs) of each layer's forward product; a conv's inputs: one window
        (batch * conv_output_side(conv, side) ** 2, conv.in_channels * conv.kernel_size[0] ** 2, conv.out_channels)
        for conv, side in conv_layers(trunk)
    ]
    layers += [
        (batch, dense.in_features, dense.out_features),
        (batch, head.in_features, head.out_features),
    ]
    forward = [(m, k, n) for m, k, n in layers] * 2  # online and target
    weight_grads = [(k, m, n) for m, k, n in layers]  # dW = X^T dY: [k, m] x [m, n]
    input_grads = [(m, n, k) for m, k, n in layers[1:]]  # dX = dY W^T: [m, n] x [n, k]
    return forward + weight_grads + input_grads


def gemm_floor_ms(network: torch.nn.Module, batch: int = 32, repeats: int = 50) -> dict[str, float]:
    """The measured arithmetic floor of an update: the best time of each of its GEMMs in torch, summed.

    Returns the floor in ms, the multiply-adds, and the GEMM rate that implies (GFLOP/s).
    """
    total, macs = 0.0, 0
    for m, k, n in update_gemms(network, batch):
        a, b = torch.randn(m, k), torch.randn(k, n)
        torch.mm(a, b)
        best = min(_timed(lambda a=a, b=b: torch.mm(a, b), repeats) for _ in range(3))
        total += best
        macs += m * k * n
    return {"floor_ms": 1e3 * total, "multiply_adds": macs, "gflop_per_s": 2 * macs / total / 1e9}


def main(argv: list[str] | None = None) -> int:
    """Measure the levers and print (and with ``--json`` write) the results; returns the exit status."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="24,84", help='Catch sizes, comma-separated ("": none)')
    parser.add_argument("--only", default=None, help="levers, comma-separated (default: all)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--train-steps", type=int, default=800, help="env steps per train() timing")
    parser.add_argument("--calls", type=int, default=40, help="updates per update timing (acts: 5x)")
    parser.add_argument("--profile-steps", type=int, default=2000)
    parser.add_argument("--sb3", action="store_true", help="also SB3's DQN-clipped on Pac-Boy (about a minute)")
    parser.add_argument("--sb3-steps", type=int, default=200, help="env steps per SB3 train() timing")
    parser.add_argument("--soc", action="store_true", help="also soc_dqn on Catch 24 (its low agent's update)")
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
    use_one_thread()
    report: dict[str, Any] = {"machine": machine(), "versions": versions(), "torch_threads": 1, "results": []}
    for size in (int(s) for s in args.sizes.split(",") if s.strip()):  # --sizes "": none (e.g. --soc only)
        learner = steady_learner(size)
        case: dict[str, Any] = {"size": size}
        case["update_floor"] = gemm_floor_ms(learner.agent.online, learner.agent.config.batch_size)
        case["profile_us_per_step"] = profile_step(learner, args.profile_steps)
        case["levers"] = [measure_lever(learner, name, args.repeats, args.train_steps, args.calls) for name in levers]
        report["results"].append(case)
        floor = case["update_floor"]
        print(
            f"Catch {size}: update floor {floor['floor_ms']:.2f} ms ({floor['multiply_adds'] / 1e6:.1f}M multiply-adds "
            f"at {floor['gflop_per_s']:.0f} GFLOP/s)"
        )
        print(f"Catch {size}: profile (us per env step) " + ", ".join(
            f"{k} {v:.0f}" for k, v in case["profile_us_per_step"].items()
        ))  # fmt: skip
        for row in case["levers"]:
            print(
                f"  {row['lever']:17s} train x{row['train']['speedup']:.2f}  update x{row['update']['speedup']:.2f} "
                f"({row['update']['off_ms']:.2f} -> {row['update']['on_ms']:.2f} ms)  act x{row['act']['speedup']:.2f} "
                f"({row['act']['off_us']:.0f} -> {row['act']['on_us']:.0f} us)"
            )
    if args.soc:
        report["soc_catch24"] = measure_soc(args.repeats, args.train_steps, args.calls)
        for row in report["soc_catch24"]:
            train, update = row["train"], row["low_update"]
            print(
                f"soc_dqn, Catch 24: {row['lever']:17s} train {train['off_steps_per_s']:.0f} -> "
                f"{train['on_steps_per_s']:.0f} steps/s (x{train['speedup']:.2f}), low update "
                f"{update['off_ms']:.2f} -> {update['on_ms']:.2f} ms (x{update['speedup']:.2f})"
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
