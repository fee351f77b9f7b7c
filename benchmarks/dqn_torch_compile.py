"""Does ``torch.compile`` speed up our flat DQN on the CPU? Eager against compiled, one process.

Builds ``FlatDQNCatch`` (Catch 24, the paper's network and settings, one torch thread),
fills the replay past ``learning_starts``, and times ``DQNAgent.update()`` (one batch-32
gradient step) and ``DQNAgent.greedy()`` (one observation) in CPU milliseconds, best of
three, eager and then with ``torch.compile`` of the online network, the target network
and the RMSprop step (inductor's C++ backend), in each of two modes. Prints one JSON
object (``docs/results/dqn_torch_compile.json`` holds a run). Takes about 2 minutes.

Usage::

    python benchmarks/dqn_torch_compile.py
"""

from __future__ import annotations

import json
import time

import numpy as np
import torch

from baselines.dqn.agent import DQNAgent
from baselines.dqn.catch import FlatDQNCatch

MODES = ("default", "max-autotune-no-cudagraphs")


def fresh_agent() -> DQNAgent:
    """The flat DQN of Catch 24, seed 0, with 1500 transitions stored (learning started at 1000)."""
    learner = FlatDQNCatch(seed=0, size=24)
    learner.train(1500)
    return learner.agent


def update_ms(agent: DQNAgent, n: int) -> float:
    """CPU milliseconds per ``update()``, over ``n`` of them."""
    start = time.process_time()
    for _ in range(n):
        agent.update()
    return (time.process_time() - start) / n * 1e3


def act_ms(agent: DQNAgent, obs: np.ndarray, n: int) -> float:
    """CPU milliseconds per ``greedy(obs)``, over ``n`` calls."""
    start = time.process_time()
    for _ in range(n):
        agent.greedy(obs)
    return (time.process_time() - start) / n * 1e3


def main() -> None:
    """Print ``{"eager_update_ms", "eager_act_ms", "<mode>_compile_s", "<mode>_update_ms", ...}``."""
    torch.set_num_threads(1)
    obs = np.zeros((1, 1, 24, 24), np.uint8)
    out: dict[str, float | str] = {}
    agent = fresh_agent()
    update_ms(agent, 20)  # warm-up
    out["eager_update_ms"] = min(update_ms(agent, 200) for _ in range(3))
    out["eager_act_ms"] = min(act_ms(agent, obs, 500) for _ in range(3))
    for mode in MODES:
        agent = fresh_agent()
        start = time.time()
        agent.online = torch.compile(agent.online, mode=mode)
        agent.target = torch.compile(agent.target, mode=mode)
        agent.optimizer.step = torch.compile(agent.optimizer.step, mode=mode)
        try:
            update_ms(agent, 3)
            act_ms(agent, obs, 3)
        except Exception as error:  # report a failed compilation, do not hide it
            out[mode] = f"failed: {type(error).__name__}: {error}"[:300]
            continue
        out[f"{mode}_compile_s"] = time.time() - start  # includes the first calls (compilation happens there)
        update_ms(agent, 20)
        out[f"{mode}_update_ms"] = min(update_ms(agent, 200) for _ in range(3))
        out[f"{mode}_act_ms"] = min(act_ms(agent, obs, 500) for _ in range(3))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
