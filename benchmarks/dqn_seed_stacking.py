"""Seed stacking for the flat DQN on the CPU: per-seed modules, the hand-written stack, or ``torch.func``?

Measures, in one process with one torch thread, on the Catch flat network
(``PaperQNetwork((1, size, size), 3)``, as ``FlatDQNCatch`` builds it: conv1 padded 1 for
Catch 24), batch 32 (the ``DQNConfig`` defaults for every hyper-parameter), replay buffers
filled with random uint8 0/1 screens from seeded generators (seed s holds the same data and
draws the same minibatch indices in every variant):

(a) ``DQNAgent.update()`` for 1 seed, and for S seeds one after the other (S agents);
(b) ``StackedDQNAgent.update()`` (``baselines.dqn.stacked``) for 1 seed and for S seeds,
    with the default ``seed_chunk`` (1 on the CPU) and with ``seed_chunk=S`` (one pass);
(c) a ``torch.func`` stack: the S networks' parameters stacked by ``stack_module_state``, the
    Huber loss through ``functional_call``, ``vmap(grad_and_value(loss))`` over the seeds
    (``grad`` plus the loss, which ``update()`` returns), the target through a vmapped
    forward, and ``torch.optim.RMSprop(foreach=True)`` on the stacked tensors with
    ``DQNConfig``'s hyper-parameters, for 1 and S seeds. Its gradients are checked once
    against autograd on each seed's own ``nn.Module`` (``torch.allclose``, float32 tolerances);
(d) acting: the greedy action for one observation per seed: ``DQNAgent.greedy`` (one call
    per seed), ``StackedDQNAgent.greedy`` (one pass), and a vmapped ``functional_call``.

Each timing: a warm-up, then the median over repeats of a fixed number of calls
(``time.perf_counter``, wall clock); the repeats go round-robin over all variants so that
drift on the machine hits them alike. Reported: ms per call (a call updates, or acts for,
all of its S seeds), ms per seed, and the ratio to (a)'s 1-seed number of the same run
(``DQNAgent.update`` for updates, ``DQNAgent.greedy`` for acting).

Denormals: everything runs with ``torch.set_flush_denormal(False)`` (torch's default);
``--flush-denormal`` repeats the whole run with ``True``. A fresh optimizer's square averages
reach the denormal range only after some 1500 updates of zero gradient (decay 0.95), so to
see that regime pass ``--age-updates 2000`` (untimed updates before the warm-up).

Run it on a quiet machine (the numbers are only worth something there)::

    python benchmarks/dqn_seed_stacking.py                      # Catch 24, S = 5, ~1-2 min
    python benchmarks/dqn_seed_stacking.py --flush-denormal --json seed_stacking.json
    python benchmarks/dqn_seed_stacking.py --quick              # smoke run, a few seconds
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import platform
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch.func import functional_call, grad_and_value, stack_module_state, vmap

from baselines.dqn.agent import DQNAgent, DQNConfig
from baselines.dqn.networks import PaperQNetwork
from baselines.dqn.stacked.agent import StackedDQNAgent, StackedReplay

NUM_ACTIONS = 3
"""Catch's flat actions (left, stay, right)."""
INIT_SEED, DATA_SEED, REPLAY_SEED = 1000, 2000, 3000
"""Roots of the network initialisation, replay contents and minibatch streams (seed s adds s)."""
GRAD_RTOL, GRAD_ATOL = 1e-4, 1e-6
"""float32 tolerances of the gradient check (those of ``tests/test_stacked_dqn.py``)."""


# -- data and networks -----------------------------------------------------------------------
@dataclass
class SeedData:
    """Replay contents of one seed (``capacity`` transitions) and the observation it acts on."""

    obs: np.ndarray
    next_obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    discounts: np.ndarray
    act_obs: np.ndarray


def make_data(num_seeds: int, capacity: int, size: int, gamma: float) -> list[SeedData]:
    """Random replay contents per seed: uint8 0/1 screens, random actions, rewards and terminations."""
    out = []
    for s in range(num_seeds):
        rng = np.random.default_rng([DATA_SEED, s])
        shape = (capacity, 1, size, size)
        out.append(
            SeedData(
                obs=rng.integers(0, 2, shape, dtype=np.uint8),
                next_obs=rng.integers(0, 2, shape, dtype=np.uint8),
                actions=rng.integers(0, NUM_ACTIONS, capacity).astype(np.int64),
                rewards=rng.choice(np.array([-1.0, 0.0, 1.0], np.float32), capacity),
                discounts=np.where(rng.random(capacity) < 0.05, 0.0, gamma).astype(np.float32),
                act_obs=rng.integers(0, 2, (1, size, size), dtype=np.uint8),
            )
        )
    return out


def make_network(seed: int, size: int) -> PaperQNetwork:
    """Seed ``seed``'s flat Catch network, initialised from ``torch.manual_seed(INIT_SEED + seed)``."""
    torch.manual_seed(INIT_SEED + seed)
    return PaperQNetwork((1, size, size), NUM_ACTIONS)


def replay_rngs(num_seeds: int) -> list[np.random.Generator]:
    """The minibatch generators of seeds 0 .. S-1 (fresh: every variant draws the same indices)."""
    return [np.random.default_rng([REPLAY_SEED, s]) for s in range(num_seeds)]


def fill_stacked(buffer: StackedReplay, data: Sequence[SeedData]) -> None:
    """Fill a :class:`StackedReplay` of ``len(data)`` seeds to capacity with ``data``."""
    for s, d in enumerate(data):
        buffer.obs[s], buffer.next_obs[s], buffer.actions[s] = d.obs, d.next_obs, d.actions
        buffer.rewards[s], buffer.discounts[s] = d.rewards, d.discounts
    buffer.position, buffer.size = 0, buffer.capacity


def make_dqn_agent(seed: int, data: SeedData, size: int, config: DQNConfig) -> DQNAgent:
    """A :class:`DQNAgent` for seed ``seed`` with a full replay buffer."""
    agent = DQNAgent(
        make_network(seed, size), NUM_ACTIONS, (1, size, size), config, np.random.default_rng([REPLAY_SEED, seed])
    )
    buf = agent.buffer
    buf.obs[:], buf.next_obs[:], buf.actions[:] = data.obs, data.next_obs, data.actions
    buf.rewards[:], buf.discounts[:] = data.rewards, data.discounts
    buf.position, buf.size = 0, buf.capacity
    return agent


def make_stacked_agent(
    data: Sequence[SeedData], size: int, config: DQNConfig, seed_chunk: int | None
) -> StackedDQNAgent:
    """A :class:`StackedDQNAgent` of ``len(data)`` seeds with full replay buffers."""
    num_seeds = len(data)
    networks = [make_network(s, size) for s in range(num_seeds)]
    agent = StackedDQNAgent(
        networks, NUM_ACTIONS, (1, size, size), config, replay_rngs(num_seeds), seed_chunk=seed_chunk
    )
    fill_stacked(agent.buffer, data)
    return agent


# -- the torch.func stack --------------------------------------------------------------------
class FuncStackedDQN:
    """DQN updates of S seeds with ``torch.func``: stacked parameters, ``vmap(grad)``, torch's RMSprop.

    Args:
        data: the S seeds' replay contents.
        size: the Catch screen side.
        config: the hyper-parameters (batch size, Huber delta, RMSprop).
    """

    def __init__(self, data: Sequence[SeedData], size: int, config: DQNConfig) -> None:
        self.num_seeds = len(data)
        self.config = config
        networks = [make_network(s, size) for s in range(self.num_seeds)]
        self.base = copy.deepcopy(networks[0]).to("meta")
        params, buffers = stack_module_state(networks)
        if buffers:
            raise ValueError("PaperQNetwork was expected to have no buffers")
        # leaves without autograd history: the gradients come from the grad transform alone
        self.params = {name: p.detach() for name, p in params.items()}
        self.target = {name: p.clone() for name, p in self.params.items()}
        self.optimizer = torch.optim.RMSprop(
            list(self.params.values()),
            lr=config.learning_rate,
            alpha=config.rms_alpha,
            eps=config.rms_eps,
            momentum=config.momentum,
            foreach=True,
        )
        self.buffer = StackedReplay(self.num_seeds, config.buffer_size, (1, size, size))
        fill_stacked(self.buffer, data)
        self.replay_rngs = replay_rngs(self.num_seeds)
        self.q_values = vmap(self._q_one)
        """``(params [S, ...], obs [S, B, C, H, W]) -> Q [S, B, A]``."""
        self.grads_and_losses = vmap(grad_and_value(self._loss_one))
        """``(params, obs, actions [S, B], target [S, B]) -> (grads [S, ...], losses [S])``."""

    def _q_one(self, params: dict[str, torch.Tensor], obs: torch.Tensor) -> torch.Tensor:
        return functional_call(self.base, params, (obs,))

    def _loss_one(
        self, params: dict[str, torch.Tensor], obs: torch.Tensor, actions: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        q = self._q_one(params, obs).gather(1, actions[:, None]).squeeze(1)
        return F.huber_loss(q, target, delta=self.config.huber_delta)

    def batch(self) -> dict[str, torch.Tensor]:
        """One minibatch per seed, as ``StackedDQNAgent.update`` samples it."""
        batch = self.buffer.sample(self.config.batch_size, self.replay_rngs)
        return {k: torch.from_numpy(v) for k, v in batch.items()}

    def targets(self, t: dict[str, torch.Tensor]) -> torch.Tensor:
        """``r + discount * max_a' Q_target(s', a')`` per seed, ``float32[S, B]``."""
        with torch.no_grad():
            return t["rewards"] + t["discounts"] * self.q_values(self.target, t["next_obs"]).max(dim=2).values

    def update(self) -> np.ndarray:
        """One gradient step per seed on its own minibatch; returns the S losses."""
        t = self.batch()
        target = self.targets(t)
        with torch.no_grad():  # the outer no_grad records nothing; grad_and_value still differentiates
            grads, losses = self.grads_and_losses(self.params, t["obs"], t["actions"], target)
        for name, p in self.params.items():
            p.grad = grads[name]
        self.optimizer.step()
        return losses.numpy()

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """``int64[S, B]``: each seed's greedy actions for ``obs`` (``[S, B, C, H, W]``)."""
        with torch.inference_mode():
            return self.q_values(self.params, torch.as_tensor(obs)).argmax(dim=2).numpy()


def check_func_grads(data: Sequence[SeedData], size: int, config: DQNConfig) -> dict[str, Any]:
    """The ``torch.func`` stack's losses and gradients against autograd on each seed's ``nn.Module``, once."""
    func = FuncStackedDQN(data, size, config)
    t = func.batch()
    target = func.targets(t)
    with torch.no_grad():
        grads, losses = func.grads_and_losses(func.params, t["obs"], t["actions"], target)
    worst_abs, worst_rel, ok = 0.0, 0.0, True
    for s in range(len(data)):
        module = make_network(s, size)  # the same initial weights as the stack's seed s
        with torch.no_grad():
            expected_target = t["rewards"][s] + t["discounts"][s] * module(t["next_obs"][s]).max(dim=1).values
        q = module(t["obs"][s]).gather(1, t["actions"][s][:, None]).squeeze(1)
        loss = F.huber_loss(q, expected_target, delta=config.huber_delta)
        loss.backward()
        ok &= torch.allclose(target[s], expected_target, rtol=GRAD_RTOL, atol=GRAD_ATOL)
        ok &= torch.allclose(losses[s], loss.detach(), rtol=GRAD_RTOL, atol=GRAD_ATOL)
        for name, p in module.named_parameters():
            got, want = grads[name][s], p.grad
            ok &= torch.allclose(got, want, rtol=GRAD_RTOL, atol=GRAD_ATOL)
            err = (got - want).abs()
            worst_abs = max(worst_abs, float(err.max()))
            big = want.abs() > GRAD_ATOL  # relative error where the gradient is not ~0
            if big.any():
                worst_rel = max(worst_rel, float((err[big] / want.abs()[big]).max()))
    return {
        "ok": bool(ok),
        "seeds": len(data),
        "rtol": GRAD_RTOL,
        "atol": GRAD_ATOL,
        "max_abs_error": worst_abs,
        "max_rel_error": worst_rel,
    }


# -- timing ----------------------------------------------------------------------------------
@dataclass
class Case:
    """One timed variant: ``call()`` updates (or acts for) ``seeds`` seeds once."""

    kind: str
    """"update" or "act"."""
    method: str
    seeds: int
    call: Callable[[], Any]
    calls: int
    """Calls per repeat."""
    times_ms: list[float] = field(default_factory=list)
    """ms per call of each repeat."""

    @property
    def ms(self) -> float:
        """Median ms per call over the repeats."""
        return statistics.median(self.times_ms)


def build_cases(data: Sequence[SeedData], size: int, config: DQNConfig, args: argparse.Namespace) -> list[Case]:
    """Every variant of (a) to (d), built fresh (new weights, optimizer states and replay streams)."""
    num_seeds = len(data)
    up, act = args.update_calls, args.act_calls
    agents = [make_dqn_agent(s, data[s], size, config) for s in range(num_seeds)]
    act_obs = np.stack([d.act_obs for d in data])  # [S, 1, N, N]
    cases = [Case("update", "DQNAgent.update", 1, agents[0].update, up)]
    cases.append(Case("act", "DQNAgent.greedy", 1, lambda: agents[0].greedy(act_obs[:1]), act))
    stacked_one = make_stacked_agent(data[:1], size, config, None)
    func_one = FuncStackedDQN(data[:1], size, config)
    cases.append(Case("update", "StackedDQNAgent.update", 1, stacked_one.update, up))
    cases.append(Case("update", "torch.func vmap(grad) + RMSprop", 1, func_one.update, up))
    cases.append(Case("act", "StackedDQNAgent.greedy", 1, lambda: stacked_one.greedy(act_obs[:1, None]), act))
    cases.append(Case("act", "torch.func vmap(functional_call)", 1, lambda: func_one.greedy(act_obs[:1, None]), act))
    if num_seeds == 1:
        return cases

    def update_all() -> None:
        for agent in agents:
            agent.update()

    def greedy_all() -> None:
        for s, agent in enumerate(agents):
            agent.greedy(act_obs[s : s + 1])

    stacked_default = make_stacked_agent(data, size, config, None)
    stacked_all = make_stacked_agent(data, size, config, num_seeds)
    func_all = FuncStackedDQN(data, size, config)
    cases.append(Case("update", "DQNAgent.update x S, one after another", num_seeds, update_all, up))
    cases.append(
        Case(
            "update",
            f"StackedDQNAgent.update, default seed_chunk={stacked_default.seed_chunk}",
            num_seeds,
            stacked_default.update,
            up,
        )
    )
    cases.append(Case("update", f"StackedDQNAgent.update, seed_chunk={num_seeds}", num_seeds, stacked_all.update, up))
    cases.append(Case("update", "torch.func vmap(grad) + RMSprop", num_seeds, func_all.update, up))
    cases.append(Case("act", "DQNAgent.greedy x S, one after another", num_seeds, greedy_all, act))
    cases.append(
        Case("act", "StackedDQNAgent.greedy", num_seeds, lambda: stacked_default.greedy(act_obs[:, None]), act)
    )
    cases.append(
        Case("act", "torch.func vmap(functional_call)", num_seeds, lambda: func_all.greedy(act_obs[:, None]), act)
    )
    return cases


def time_cases(cases: Sequence[Case], args: argparse.Namespace) -> None:
    """Age and warm every case, then time ``args.repeats`` rounds, round-robin over the cases."""
    for case in cases:
        extra = args.age_updates if case.kind == "update" else 0
        for _ in range(extra + args.warmup):
            case.call()
    for _ in range(args.repeats):
        for case in cases:
            call, n = case.call, case.calls
            start = time.perf_counter()
            for _ in range(n):
                call()
            case.times_ms.append((time.perf_counter() - start) / n * 1e3)


def run_once(flush_denormal: bool, data: Sequence[SeedData], config: DQNConfig, args: argparse.Namespace) -> dict:
    """Build and time every case with ``torch.set_flush_denormal(flush_denormal)``; print the table."""
    supported = torch.set_flush_denormal(flush_denormal)
    cases = build_cases(data, args.size, config, args)
    time_cases(cases, args)
    base = {kind: next(c.ms for c in cases if c.kind == kind and c.seeds == 1) for kind in ("update", "act")}
    print(f"\n-- flush_denormal={flush_denormal} (set_flush_denormal returned {supported}) --")
    header = f"{'kind':<7}{'variant':<48}{'S':>3}{'ms/call':>10}{'ms/seed':>10}{'x 1 seed':>10}"
    print(header)
    print("-" * len(header))
    rows = []
    for kind in ("update", "act"):
        for c in (c for c in cases if c.kind == kind):
            ratio = c.ms / base[kind]
            print(f"{kind:<7}{c.method:<48}{c.seeds:>3}{c.ms:>10.3f}{c.ms / c.seeds:>10.3f}{ratio:>10.2f}")
            rows.append(
                {
                    "kind": kind,
                    "method": c.method,
                    "seeds": c.seeds,
                    "ms_per_call": c.ms,
                    "ms_per_seed": c.ms / c.seeds,
                    "ratio_to_dqn_agent_one_seed": ratio,
                    "repeats_ms": c.times_ms,
                    "calls_per_repeat": c.calls,
                }
            )
    print("(x 1 seed: against DQNAgent.update for updates, DQNAgent.greedy for acting, 1 seed, this run)")
    return {"flush_denormal": flush_denormal, "flush_denormal_supported": bool(supported), "cases": rows}


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (or what ``platform`` knows)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The command line (see the module docs)."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--size", type=int, default=24, help="Catch screen side N (default 24)")
    p.add_argument("--seeds", type=int, default=5, help="S, seeds stacked (default 5)")
    p.add_argument("--quick", action="store_true", help="smoke run: a small replay, few calls (timings meaningless)")
    p.add_argument("--flush-denormal", action="store_true", help="repeat the run with torch.set_flush_denormal(True)")
    p.add_argument("--age-updates", type=int, default=0, help="untimed updates per case before the warm-up")
    p.add_argument("--warmup", type=int, default=None, help="untimed calls per case (default 10, quick 2)")
    p.add_argument("--repeats", type=int, default=None, help="timed rounds; the median is reported (default 9)")
    p.add_argument("--update-calls", type=int, default=None, help="update calls per round (default 40)")
    p.add_argument("--act-calls", type=int, default=None, help="act calls per round (default 300)")
    p.add_argument("--json", metavar="OUT", default=None, help="also write the results to this JSON file")
    args = p.parse_args(argv)
    defaults = {"warmup": 2, "repeats": 3, "update_calls": 3, "act_calls": 20} if args.quick else {}
    defaults = {"warmup": 10, "repeats": 9, "update_calls": 40, "act_calls": 300, **defaults}
    for name, value in defaults.items():
        if getattr(args, name) is None:
            setattr(args, name, value)
    if args.seeds < 1 or args.size < 1 or args.repeats < 1 or args.update_calls < 1 or args.act_calls < 1:
        p.error("--seeds, --size, --repeats, --update-calls and --act-calls must be >= 1")
    return args


def main(argv: Sequence[str] | None = None) -> None:
    """Run the benchmark; print the table (and write ``--json OUT``)."""
    args = parse_args(argv)
    torch.set_num_threads(1)
    config = DQNConfig(device="cpu")
    if args.quick:
        config = dataclasses.replace(config, buffer_size=1_000)
    print(f"CPU: {cpu_model()}; torch {torch.__version__}; threads {torch.get_num_threads()}")
    print(
        f"Catch {args.size}, S={args.seeds}, batch {config.batch_size}, replay {config.buffer_size} full; "
        f"median of {args.repeats} x ({args.update_calls} updates | {args.act_calls} acts), warm-up {args.warmup}, "
        f"aged {args.age_updates} updates{'; QUICK: timings meaningless' if args.quick else ''}"
    )
    data = make_data(args.seeds, config.buffer_size, args.size, config.gamma)
    torch.set_flush_denormal(False)
    check = check_func_grads(data, args.size, config)
    print(
        f"torch.func gradients vs autograd per seed ({check['seeds']} seeds, rtol {GRAD_RTOL}, atol {GRAD_ATOL}): "
        f"{'OK' if check['ok'] else 'MISMATCH'} (max abs error {check['max_abs_error']:.2e}, "
        f"max rel error {check['max_rel_error']:.2e})"
    )
    runs = [run_once(False, data, config, args)]
    if args.flush_denormal:
        runs.append(run_once(True, data, config, args))
        torch.set_flush_denormal(False)
    if args.json:
        out = {
            "cpu": cpu_model(),
            "torch": torch.__version__,
            "threads": torch.get_num_threads(),
            "size": args.size,
            "seeds": args.seeds,
            "batch_size": config.batch_size,
            "buffer_size": config.buffer_size,
            "quick": args.quick,
            "warmup": args.warmup,
            "repeats": args.repeats,
            "update_calls": args.update_calls,
            "act_calls": args.act_calls,
            "age_updates": args.age_updates,
            "grad_check": check,
            "runs": runs,
        }
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
        print(f"wrote {args.json}")
    if not check["ok"]:
        raise SystemExit("torch.func gradients disagree with autograd")


if __name__ == "__main__":
    main()
