"""The paper's experiments, declared as data: methods (learner + settings) and budgets.

An experiment is a list of methods, each a learner name with keyword arguments, and a
budget per size (``smoke`` for tests, ``quick`` for about 15 minutes on 2 CPU cores,
``paper`` for the paper's epochs and 5 seeds). The runner builds every (method, seed)
pair from this data alone; nothing here runs anything.

Where the paper does not give a number (sweep values, the epochs of some figures) the
value is marked **(decided)** in ``notes``.
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from baselines.bench.envs import EnvSpec
from baselines.dqn.paper_table import OPTIMIZER_READINGS


@dataclass(frozen=True)
class Budget:
    """How long each (method, seed) pair runs.

    Attributes:
        epochs: number of epochs.
        train_steps: training env steps per epoch.
        eval_steps: evaluation env steps per epoch.
        seeds: default number of seeds (seeds 0 .. seeds-1).
        pretrain_steps: random-behaviour pre-training steps of the transfer experiment's
            pre-trained groups.
    """

    epochs: int
    train_steps: int
    eval_steps: int
    seeds: int
    pretrain_steps: int = 0

    @property
    def env_steps(self) -> int:
        """Training env steps per pair."""
        return self.epochs * self.train_steps


@dataclass(frozen=True)
class Method:
    """One curve of a figure: a learner with settings.

    Attributes:
        name: unique within the experiment (the ``method`` column of results.csv).
        learner: a name from :data:`baselines.bench.registry.LEARNERS`, a learner an installed
            package registers (entry-point group ``soc_envs.learners``), or an import path
            ``module:Attribute`` (:mod:`baselines.bench.registry`).
        kwargs: constructor arguments (besides ``seed``).
        params: swept parameters recorded as extra columns (e.g. ``{"comm_reward": 0.1}``).
    """

    name: str
    learner: str
    kwargs: dict[str, Any] = field(default_factory=dict)
    params: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """A figure of the paper as data.

    Attributes:
        name: the CLI name.
        reproduces: what it reproduces (figure and claim).
        methods: the curves.
        budgets: ``smoke``, ``quick`` and ``paper``; some declare ``long`` (between quick and
            paper, for learners whose paper budget does not fit a small machine).
        kind: how to plot it: "curves" (score vs epoch), "pac_boy" (score and steps, with
            the upper bound), "sweep" (final score vs the swept parameter), "score_steps"
            (score and steps per episode, with the optimal steps when measured).
        sweep: the swept parameter's name for ``kind="sweep"``.
        claims: the paper's claims this experiment tests, one line each.
        notes: decisions where the paper is silent.
        env: the env the experiment is about (:class:`~baselines.bench.envs.EnvSpec`), which
            plugin learners receive (with a sweep method's parameters merged in).
    """

    name: str
    reproduces: str
    methods: tuple[Method, ...]
    budgets: dict[str, Budget]
    kind: str = "curves"
    sweep: str | None = None
    claims: tuple[str, ...] = ()
    notes: str = ""
    env: EnvSpec | None = None

    def budget(self, name: str) -> Budget:
        """The budget called ``name``; ValueError naming the experiment's budgets otherwise."""
        if name not in self.budgets:
            raise ValueError(f"{self.name} has no {name!r} budget; its budgets: {', '.join(self.budgets)}")
        return self.budgets[name]

    def env_for(self, method: Method) -> EnvSpec | None:
        """The env ``method`` runs on: the experiment's, with the method's swept parameters."""
        return None if self.env is None else self.env.with_kwargs(**method.params)


def _catch_budgets(paper_epochs: int) -> dict[str, Budget]:
    return {
        "smoke": Budget(epochs=2, train_steps=200, eval_steps=100, seeds=1),
        # 3 seeds: the fewest with which a claim can be tested (baselines/bench/statistics.py MIN_SEEDS)
        "quick": Budget(epochs=15, train_steps=1000, eval_steps=500, seeds=3),
        "paper": Budget(epochs=paper_epochs, train_steps=1000, eval_steps=1000, seeds=5),
    }


PACBOY_BUDGETS = {
    "smoke": Budget(epochs=2, train_steps=300, eval_steps=300, seeds=1, pretrain_steps=1000),
    # SB3 DQN trains at about 150 steps/s here (learning frequency 1): 8 x 5k steps per run
    # keeps the four-method experiment near 15 minutes with --jobs 2 at 3 seeds (the fewest
    # with which a claim can be tested, baselines/bench/statistics.py MIN_SEEDS)
    "quick": Budget(epochs=8, train_steps=5_000, eval_steps=5_000, seeds=3, pretrain_steps=100_000),
    "paper": Budget(epochs=100, train_steps=20_000, eval_steps=10_000, seeds=5, pretrain_steps=100_000),
}

PACBOY_LONG = Budget(epochs=25, train_steps=20_000, eval_steps=10_000, seeds=3, pretrain_steps=100_000)
"""(decided) Pac-Boy's ``long`` budget: the paper's first 25 of 100 epochs (500k training steps), 3 seeds.

The paper budget's two SB3 DQNs (2M steps per seed at about 120 steps/s) need about 46 CPU
hours; this is the most of it a 2-core machine runs in a few sessions. Claims about the
paper's epochs read "not tested" on it (``baselines/bench/analysis.py``)."""

COMM_REWARDS = (0.0, 0.01, 0.05, 0.1, 0.5, 1.0, 2.0)
ASIS = (1, 2, 4, 8, 16)
COMM_PENALTIES = (0.0, 0.005, 0.01, 0.02, 0.05)

EXPERIMENTS: dict[str, Experiment] = {
    experiment.name: experiment
    for experiment in (
        *(
            Experiment(
                name=f"catch{size}",
                reproduces=f"Figure 'Learning speed comparison on Catch', {size}x{size}: SoC vs flat DQN",
                methods=(
                    Method("soc", "soc_dqn", {"size": size}),
                    Method("flat", "flat_dqn", {"size": size}),
                ),
                budgets=_catch_budgets(800 if size == 84 else 300),
                claims=(
                    "SoC learns much faster than the flat agent",
                    *(
                        ("the flat agent learns nothing significant in 800 epochs, while SoC converges by about 200",)
                        if size == 84
                        else ()
                    ),
                ),
                notes="(decided) paper budget 300 epochs at 24 and 48 (the paper gives 800 only for 84x84)",
                env=EnvSpec("soc/catch-v0", {"size": size}),
            )
            for size in (24, 48, 84)
        ),
        Experiment(
            name="catch24_optimizer",
            reproduces="Catch 24, SoC and flat DQN under the two readings of the table's 'momentum 0.95' "
            "(heavy-ball momentum vs RMSprop decay); decides the optimizer (docs/protocol.md)",
            methods=tuple(
                Method(f"{agent}_{reading}", learner, {"size": 24, "config": dict(fields), **clock})
                for reading, fields in OPTIMIZER_READINGS.items()
                for agent, learner, clock in (
                    # measured before the clock decision (docs/protocol.md section 5): kept, so
                    # that the missing seeds run as the committed ones did
                    ("soc", "soc_dqn", {"high_clock": "decisions"}),
                    ("flat", "flat_dqn", {}),
                )
            ),
            budgets=_catch_budgets(300),
            claims=(
                "the optimizer reading changes what the agents learn",
                "SoC learns much faster than the flat agent under either reading",
            ),
            notes="(decided) readings in baselines/dqn/paper_table.py OPTIMIZER_READINGS; paper budget 300 epochs",
            env=EnvSpec("soc/catch-v0", {"size": 24}),
        ),
        Experiment(
            name="catch_comm_reward",
            reproduces="Figure 'Effect of the communication reward', 24x24 Catch",
            methods=tuple(
                Method(f"comm_reward={c:g}", "soc_dqn", {"size": 24, "comm_reward": c}, {"comm_reward": c})
                for c in COMM_REWARDS
            ),
            budgets=_catch_budgets(300),
            kind="sweep",
            sweep="comm_reward",
            claims=(
                "performance drops when the communication reward is too low (0) or too high (2)",
                "0.1 is the best communication reward",
            ),
            notes=f"(decided) sweep values {COMM_REWARDS}; paper budget 300 epochs",
            env=EnvSpec("soc/catch-v0", {"size": 24}),
        ),
        Experiment(
            name="catch_asi",
            reproduces="Figure 'Comparing action selection intervals', 84x84 Catch",
            methods=tuple(Method(f"asi={a}", "soc_dqn", {"size": 84, "asi": a}, {"asi": a}) for a in ASIS),
            budgets=_catch_budgets(800),
            kind="sweep",
            sweep="asi",
            claims=("too frequent decisions learn slowly; too rare ones lower the final score",),
            notes=f"(decided) sweep values {ASIS}",
            env=EnvSpec("soc/catch-v0", {"size": 84}),
        ),
        Experiment(
            name="catch_comm_penalty",
            reproduces="Figure 'Effect of penalizing communication', 24x24 Catch, asi 1",
            methods=tuple(
                Method(f"penalty={p:g}", "soc_dqn", {"size": 24, "asi": 1, "comm_penalty": p}, {"comm_penalty": p})
                for p in COMM_PENALTIES
            ),
            budgets=_catch_budgets(300),
            kind="sweep",
            sweep="comm_penalty",
            claims=("near-optimal performance is kept with much less communication",),
            notes=f"(decided) sweep values {COMM_PENALTIES}; paper budget 300 epochs",
            env=EnvSpec("soc/catch-v0", {"size": 24, "asi": 1}),
        ),
        Experiment(
            name="pacboy",
            reproduces="Figure 'Learning speed comparison on Pac-Boy': SoC vs linear vs DQN-clipped vs DQN-scaled",
            methods=(
                Method("soc", "soc_tabular"),
                Method("linear", "linear"),
                Method("dqn_clipped", "dqn_clipped", {"env": "pac_boy"}),
                Method("dqn_scaled", "dqn_scaled", {"env": "pac_boy"}),
            ),
            budgets={**PACBOY_BUDGETS, "long": PACBOY_LONG},
            kind="pac_boy",
            claims=(
                "SoC converges very close to the upper bound",
                "SoC beats every baseline by far",
                "the linear baseline is the slowest",
                "DQN-clipped and DQN-scaled reach similar scores; DQN-scaled takes far more steps",
            ),
            notes="(decided) paper budget 100 epochs of 20k training steps",
            env=EnvSpec("soc/pac-boy-v0"),
        ),
        Experiment(
            name="catch_asi_clock",
            reproduces="Decision: the high agent's schedules (epsilon, learning start and frequency, target sync) "
            "counted in its decisions or in env steps, at asi 4 and 16 on 24x24 Catch (docs/protocol.md)",
            methods=tuple(
                Method(f"asi={a},{clock}", "soc_dqn", {"size": 24, "asi": a, "high_clock": clock}, {"asi": a})
                for a in (4, 16)
                for clock in ("decisions", "env_steps")
            ),
            budgets={
                **_catch_budgets(300),
                "quick": Budget(epochs=60, train_steps=1000, eval_steps=500, seeds=3),
            },
            claims=("counting the high agent's schedules in env steps changes what it learns",),
            notes="(decided) 24x24 rather than the sweep's 84x84 to keep the decision cheap; quick = 60 epochs",
            env=EnvSpec("soc/catch-v0", {"size": 24}),
        ),
        Experiment(
            name="pacboy_optimizer",
            reproduces="Pac-Boy, DQN-clipped and DQN-scaled (SB3) under the two readings of the table's "
            "'momentum 0.95'; decides the optimizer with catch24_optimizer (docs/protocol.md)",
            methods=tuple(
                Method(f"{variant}_{reading}", variant, {"env": "pac_boy", **fields})
                for reading, fields in OPTIMIZER_READINGS.items()
                for variant in ("dqn_clipped", "dqn_scaled")
            ),
            budgets={
                "smoke": PACBOY_BUDGETS["smoke"],
                # the protocol issue asks for at least 100k steps: 20 x 5k, epsilon annealed over all of it
                "quick": Budget(epochs=20, train_steps=5_000, eval_steps=5_000, seeds=3),
                "paper": PACBOY_BUDGETS["paper"],
            },
            kind="pac_boy",
            claims=("the optimizer reading changes what the agents learn",),
            notes="(decided) readings in baselines/dqn/paper_table.py OPTIMIZER_READINGS; quick = 100k training steps",
            env=EnvSpec("soc/pac-boy-v0"),
        ),
        Experiment(
            name="pacboy_transfer",
            reproduces="Figure 'Pre-training' on Pac-Boy: ghost / fruit / both pre-trained vs none",
            methods=tuple(
                Method(name, "soc_tabular", {"pretrain": which} if which else {})
                for name, which in (("none", None), ("ghosts", "ghosts"), ("fruits", "fruits"), ("both", "both"))
            ),
            budgets=PACBOY_BUDGETS,
            kind="pac_boy",
            claims=("pre-trained agents give a clear boost early on",),
            notes="(decided) 100k steps (quick and paper budgets) of random-behaviour pre-training",
            env=EnvSpec("soc/pac-boy-v0"),
        ),
        Experiment(
            name="pacboy_transfer_readings",
            reproduces="Decision: after the transfer, the pre-trained agents keep learning or are frozen "
            "('the remaining agents are trained'); Pac-Boy, ghost / fruit / both pre-trained (docs/protocol.md)",
            methods=(
                Method("none", "soc_tabular"),
                *(
                    Method(f"{which},{after}", "soc_tabular", {"pretrain": which, "after_pretrain": after})
                    for which in ("ghosts", "fruits", "both")
                    for after in ("keep_learning", "frozen")
                ),
            ),
            budgets=PACBOY_BUDGETS,
            kind="pac_boy",
            claims=("freezing the pre-trained agents changes the final score",),
            notes="(decided) 100k steps of random-behaviour pre-training, as pacboy_transfer",
            env=EnvSpec("soc/pac-boy-v0"),
        ),
    )
}
"""Every experiment by CLI name."""


# -- the paper's small examples: fruit collection and falling fruit ----------------------------

SMALL_BUDGETS = {
    "smoke": Budget(epochs=2, train_steps=400, eval_steps=200, seeds=1),
    # tabular learners on the numpy cores with 10 games per batch step: a run is ~10-20 s here
    "quick": Budget(epochs=20, train_steps=10_000, eval_steps=2_000, seeds=3),
    "paper": Budget(epochs=50, train_steps=20_000, eval_steps=10_000, seeds=5),
}
_TABULAR = {"lr": 1.0, "gamma": 0.9, "epsilon_initial": 0.1, "epsilon_final": 0.1, "num_envs": 10}
_FALLING = {"lr": 0.2, "gamma": 0.9, "epsilon": 0.1, "num_envs": 10}
_DESCENT = {"schedule": "coordinate_descent", "phase_steps": 25_000, "rounds": 4}

SMALL_EXPERIMENTS = (
    Experiment(
        name="fruit1",
        reproduces="Section 'Motivating examples' / 'Independent agents': fruit collection with one fruit, "
        "flat tabular Q vs one agent per fruit vs the horizontal + vertical agents",
        methods=(
            Method("flat", "fruit_q", {**_TABULAR, "num_fruits": 1, "decomposition": "flat"}),
            Method("per_fruit", "fruit_q", {**_TABULAR, "num_fruits": 1, "decomposition": "per_fruit"}),
            Method("axes", "fruit_q", {**_TABULAR, "num_fruits": 1, "decomposition": "axes"}),
        ),
        budgets=SMALL_BUDGETS,
        kind="score_steps",
        claims=("the independent horizontal and vertical agents learn much faster than the flat agent",),
        notes="(decided) the paper runs no fruit-collection experiment; every method uses lr 1, gamma 0.9, "
        "epsilon 0.1, 10 games per batch step, 100-step truncation; score = share of episodes that eat every fruit; "
        "with one fruit the per-fruit agent's state is the flat state, so per_fruit and flat are the same learner "
        "(identical rows, shown for reference; no claim is made about them)",
        env=EnvSpec("soc/fruit-collection-v0", {"num_fruits": 1, "max_cycles": 100}),
    ),
    Experiment(
        name="fruit5",
        reproduces="Section 'Motivating examples': fruit collection with 5 fruits, flat linear Q vs one agent per "
        "fruit with the sum and the max aggregators",
        methods=(
            Method("flat_linear", "fruit_q", {**_TABULAR, "lr": 0.2, "num_fruits": 5, "decomposition": "flat"}),
            Method("soc_sum", "fruit_q", {**_TABULAR, "num_fruits": 5, "decomposition": "per_fruit"}),
            Method(
                "soc_sum_gamma0.5",
                "fruit_q",
                {**_TABULAR, "gamma": 0.5, "num_fruits": 5, "decomposition": "per_fruit"},
            ),
            Method(
                "soc_max", "fruit_q", {**_TABULAR, "num_fruits": 5, "decomposition": "per_fruit", "aggregator": "max"}
            ),
        ),
        budgets=SMALL_BUDGETS,
        kind="score_steps",
        claims=(
            "one agent per fruit, sum aggregator, makes the learning problem much easier than the flat one",
            "one agent per fruit, max aggregator, makes the learning problem much easier than the flat one",
            "with the max aggregator the agents go for the closest fruit, which correlates well with the "
            "performance objective",
        ),
        notes="(decided) flat = linear Q on the one-hot (robot, fruit j) blocks of the fruits left (lr 0.2 = 1/n); "
        "per-fruit agents share one table; gamma 0.9 except soc_sum_gamma0.5; 100-step truncation",
        env=EnvSpec("soc/fruit-collection-v0", {"num_fruits": 5, "max_cycles": 100}),
    ),
    Experiment(
        name="falling_fruit",
        reproduces="Section 'Stability': falling fruit, acyclic vs cyclic decomposition, parallel learning vs "
        "grouped coordinate descent (and the flat agent)",
        methods=(
            Method("flat", "falling_fruit_q", {**_FALLING, "decomposition": "flat"}),
            Method("acyclic_parallel", "falling_fruit_q", {**_FALLING, "decomposition": "acyclic"}),
            Method("acyclic_descent", "falling_fruit_q", {**_FALLING, "decomposition": "acyclic", **_DESCENT}),
            Method("cyclic_parallel", "falling_fruit_q", {**_FALLING, "decomposition": "cyclic"}),
            Method("cyclic_descent", "falling_fruit_q", {**_FALLING, "decomposition": "cyclic", **_DESCENT}),
        ),
        budgets=SMALL_BUDGETS,
        claims=(
            "the acyclic decomposition learns stably in parallel (as well as agent by agent in topological order)",
            "the cyclic decomposition has no parallel guarantee; a few rounds of grouped coordinate descent give "
            "a fixed point",
        ),
        notes="(decided) the paper runs no falling-fruit experiment; W = H = 10, reach 2, lr 0.2, gamma 0.9, "
        "epsilon 0.1 per agent; coordinate descent: 25k-step phases, body then arm, 4 rounds, then frozen",
        env=EnvSpec("soc/falling-fruit-v0"),
    ),
)
EXPERIMENTS.update({experiment.name: experiment for experiment in SMALL_EXPERIMENTS})


# -- methods added on the command line (plugins) ----------------------------------------------

METHOD_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.=,+-]*$")
"""What a method name may look like (it names a folder): letters, digits and ``_ . = , + -``."""


def parse_method_specs(methods: list[str], method_kwargs: list[str]) -> list[Method]:
    """Methods from ``--method NAME=LEARNER`` and ``--method-kwargs NAME=JSON`` (or ``NAME=@file.json``).

    ``LEARNER`` is an import path ``module:Attribute`` or a registered learner name; the
    JSON must be an object of keyword arguments.

    Raises:
        ValueError: a malformed spec, a bad name, a duplicate, invalid JSON, or keyword
            arguments for a method that is not added.
    """
    out: dict[str, Method] = {}
    for spec in methods:
        name, sep, learner = spec.partition("=")
        if not sep or not name or not learner:
            raise ValueError(f"--method {spec!r}: expected NAME=module:Attribute (or NAME=registered_learner)")
        if not METHOD_NAME.match(name):
            raise ValueError(f"--method {spec!r}: the name {name!r} must match {METHOD_NAME.pattern}")
        if name in out:
            raise ValueError(f"--method {name!r} is given twice")
        out[name] = Method(name, learner)
    for spec in method_kwargs:
        name, sep, text = spec.partition("=")
        if not sep or name not in out:
            raise ValueError(
                f"--method-kwargs {spec!r}: expected NAME=JSON for a method added with --method (added: {sorted(out)})"
            )
        if text.startswith("@"):
            try:
                text = Path(text[1:]).read_text()
            except OSError as error:
                raise ValueError(f"--method-kwargs {name}: cannot read {text[1:]!r} ({error})") from None
        try:
            kwargs = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"--method-kwargs {name}: not valid JSON ({error})") from None
        if not isinstance(kwargs, dict):
            raise ValueError(f"--method-kwargs {name}: expected a JSON object of keyword arguments, got {text!r}")
        out[name] = dataclasses.replace(out[name], kwargs=kwargs)
    return list(out.values())


def with_methods(experiment: Experiment, extra: list[Method] = (), only: list[str] | None = None) -> Experiment:
    """``experiment`` with ``extra`` methods added and, if ``only`` is given, just those methods.

    Raises:
        ValueError: an added method reuses a name of the experiment, or ``only`` names an
            unknown method.
    """
    names = [m.name for m in experiment.methods]
    clash = sorted({m.name for m in extra} & set(names))
    if clash:
        raise ValueError(f"method name(s) {clash} already belong to {experiment.name}; choose another --method NAME")
    methods = (*experiment.methods, *extra)
    if only is not None:
        known = {m.name for m in methods}
        unknown = sorted(set(only) - known)
        if unknown:
            raise ValueError(f"--only names unknown method(s) {unknown}; {experiment.name} has {sorted(known)}")
        methods = tuple(m for m in methods if m.name in set(only))
    return dataclasses.replace(experiment, methods=methods)


def experiment_from_config(config: dict[str, Any]) -> Experiment:
    """The experiment a results folder's ``config.json`` describes, with every method it records.

    Raises:
        ValueError: an unknown experiment name, or a method entry that is not a Method's fields.
    """
    name = config.get("experiment")
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    experiment = EXPERIMENTS[name]
    recorded = config.get("methods")
    if not recorded:
        return experiment
    try:
        methods = tuple(Method(**m) for m in recorded)
    except TypeError as error:
        raise ValueError(f"config.json of {name}: a method entry is malformed ({error})") from None
    return dataclasses.replace(experiment, methods=methods)
