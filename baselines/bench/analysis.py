"""Read results rows, summarise each method with CIs, and judge the paper's claims by stated rules.

Every number here comes from :mod:`baselines.bench.statistics` (per-seed scores, interquartile
means, bootstrap CIs, probability of improvement), so reports, figures and the README table
agree.

**Per method** (:class:`MethodSummary`): the mean and the interquartile mean over seeds of each
seed's last-:data:`~baselines.bench.statistics.LAST_EPOCHS`-epoch score ("final"), and the mean
over seeds of each seed's mean over all epochs ("auc", the area under the curve per epoch), each
with a 95% bootstrap CI; the same last-10-epoch means of steps per episode, upper bound and
communication probability.

**Claims** (:func:`check_claims`): each claim of an experiment has a rule that the data could
fail, stated in the verdict (:class:`Verdict`). The outcomes:

- ``supported``: the rule holds;
- ``not supported``: the rule was tested and does not hold (e.g. the CIs overlap);
- ``contradicted``: the data show the opposite at the 95% level;
- ``not tested``: the data cannot test the claim: a budget below what the claim is about
  (fewer epochs than the claim names, nobody has left random play, both methods at the
  step cap) or fewer than :data:`~baselines.bench.statistics.MIN_SEEDS` seeds.

"A is better than B" (:func:`compare`) means: A's CI lies wholly above B's, or the
probability that a seed of A beats a seed of B has a CI wholly above 0.5.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.bench import statistics as st
from baselines.bench.experiments import EXPERIMENTS, Experiment
from baselines.bench.statistics import Interval
from baselines.dqn.paper_table import OPTIMIZER_READINGS

SUPPORTED, NOT_SUPPORTED, CONTRADICTED, NOT_TESTED = "supported", "not supported", "contradicted", "not tested"
OUTCOMES = (SUPPORTED, NOT_SUPPORTED, CONTRADICTED, NOT_TESTED)


@dataclass
class MethodSummary:
    """One method's numbers over seeds (every interval a 95% bootstrap CI over seeds).

    Attributes:
        method: the method name.
        seeds: seeds with at least one epoch.
        epochs: epochs of the shortest seed (the curves are compared up to it).
        last_epochs: epochs averaged into a seed's final score (10; the last half of a run
            shorter than 20 epochs, :func:`~baselines.bench.statistics.final_epochs`).
        final: mean over seeds of each seed's last-``last_epochs`` mean score.
        final_iqm: the interquartile mean of the same per-seed values.
        auc: mean over seeds of each seed's mean score over all epochs.
        steps: like ``final``, for steps per episode.
        upper_bound: like ``final``, for the upper bound (Pac-Boy), else None.
        comm_prob: like ``final``, for the communication probability, else None.
        params: the swept parameters of the method.
        seed_final, seed_auc, seed_steps: ``float[seeds]``, the per-seed values behind them.
    """

    method: str
    seeds: int
    epochs: int
    last_epochs: int
    final: Interval
    final_iqm: Interval
    auc: Interval
    steps: Interval
    upper_bound: Interval | None
    comm_prob: Interval | None
    params: dict[str, float]
    seed_final: np.ndarray = field(repr=False)
    seed_auc: np.ndarray = field(repr=False)
    seed_steps: np.ndarray = field(repr=False)


def curves(rows: list[dict[str, Any]], column: str = "score") -> dict[str, np.ndarray]:
    """Per method, ``float[seeds, epochs]`` of ``column`` (truncated to the shortest seed)."""
    by_method: dict[str, dict[int, list[tuple[int, float]]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        value = row.get(column)
        by_method[row["method"]][row["seed"]].append((row["epoch"], math.nan if value is None else float(value)))
    out = {}
    for method, seeds in by_method.items():
        series = [[v for _, v in sorted(points)] for _, points in sorted(seeds.items())]
        length = min(len(s) for s in series)
        out[method] = np.array([s[:length] for s in series], dtype=float)
    return out


def _optional(table: np.ndarray | None) -> Interval | None:
    if table is None or table.size == 0 or np.all(np.isnan(table)):
        return None
    return st.interval(st.per_seed_final(table))


def summarise(
    rows: list[dict[str, Any]],
    method_order: list[str] | None = None,
    params: dict[str, dict[str, float]] | None = None,
) -> list[MethodSummary]:
    """A :class:`MethodSummary` per method, in ``method_order`` (else order of appearance).

    ``params`` gives each method's swept parameters (from the experiment's declaration).
    """
    scores = curves(rows)
    steps = curves(rows, "steps_per_episode")
    upper = curves(rows, "upper_bound")
    comm = curves(rows, "comm_prob")
    params = params or {}
    order = [m for m in (method_order or list(scores)) if m in scores]
    summaries = []
    for method in order:
        table = scores[method]
        seed_final = st.per_seed_final(table)
        seed_steps = st.per_seed_final(steps[method])
        summaries.append(
            MethodSummary(
                method=method,
                seeds=table.shape[0],
                epochs=table.shape[1],
                last_epochs=st.final_epochs(table.shape[1]),
                final=st.interval(seed_final),
                final_iqm=st.interval(seed_final, "iqm"),
                auc=st.interval(st.per_seed_auc(table)),
                steps=st.interval(seed_steps),
                upper_bound=_optional(upper.get(method)),
                comm_prob=_optional(comm.get(method)),
                params=params.get(method, {}),
                seed_final=seed_final,
                seed_auc=st.per_seed_auc(table),
                seed_steps=seed_steps,
            )
        )
    return summaries


# -- verdicts ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Verdict:
    """The judgement of one claim.

    Attributes:
        claim: the claim, as the experiment declares it.
        outcome: one of :data:`OUTCOMES`.
        rule: what the data must show for ``supported``.
        evidence: the numbers the rule was applied to (estimates with their CIs).
    """

    claim: str
    outcome: str
    rule: str
    evidence: str

    def __post_init__(self) -> None:
        if self.outcome not in OUTCOMES:
            raise ValueError(f"outcome must be one of {OUTCOMES}, got {self.outcome!r}")

    def text(self) -> str:
        """``outcome: evidence (rule: ...)``, one line."""
        return f"{self.outcome}: {self.evidence} (rule: {self.rule})"


@dataclass(frozen=True)
class Comparison:
    """Whether per-seed values ``a`` beat ``b`` (:func:`compare`)."""

    a: Interval
    b: Interval
    improvement: Interval
    """P(a seed of A beats a seed of B), with its CI."""

    @property
    def testable(self) -> bool:
        """Both sides have enough seeds for intervals."""
        return self.a.has_ci and self.b.has_ci and self.improvement.has_ci

    @property
    def better(self) -> bool:
        """A is better: A's CI wholly above B's, or P(A > B)'s CI wholly above 0.5."""
        return self.testable and (self.a.above(self.b) or self.improvement.low > 0.5)

    @property
    def worse(self) -> bool:
        """A is worse, by the same rule the other way round."""
        return self.testable and (self.b.above(self.a) or self.improvement.high < 0.5)

    def text(self, digits: int = 2) -> str:
        """``A [..] vs B [..], P(A > B) = p [..]``."""
        return f"{self.a.text(digits)} vs {self.b.text(digits)}, P(>) {self.improvement.text(2)}"


def compare(a: np.ndarray, b: np.ndarray) -> Comparison:
    """Compare two methods' per-seed values (higher is better; negate for lower-is-better)."""
    return Comparison(st.interval(a), st.interval(b), st.probability_of_improvement(a, b))


BETTER_RULE = "CIs do not overlap, or P(a seed beats a seed) has a CI above 0.5"

LEFT_RANDOM_CATCH = -0.6
"""A Catch score above this has clearly left random play (about -0.91 at 24 px, lower on larger screens)."""
NEAR_OPTIMAL_CATCH = 0.9
"""A Catch score at or above this counts as near-optimal (greedy evaluation: 1 catches every ball)."""
CONVERGED_MARGIN = 0.1
"""Converged by epoch E: the per-seed gain from the 10 epochs before E to the last 10 has a CI below this."""
SIMILAR_SHARE = 0.1
"""Two scores are similar when the CI of their difference lies within this share of the larger one."""
FAR_MORE = 1.5
""""Far more steps": at least this ratio of the means, and better by the CI rule."""


def _few_seeds(claim: str, rule: str, *summaries: MethodSummary) -> Verdict | None:
    few = [s for s in summaries if s.final.n < st.MIN_SEEDS]
    if not few:
        return None
    names = ", ".join(f"{s.method} {s.final.n}" for s in few)
    return Verdict(claim, NOT_TESTED, rule, f"too few seeds for a CI ({names}; a verdict needs >= {st.MIN_SEEDS})")


def _missing(claims: tuple[str, ...], what: str) -> list[Verdict]:
    return [Verdict(c, NOT_TESTED, "-", what) for c in claims]


def _by_name(summaries: list[MethodSummary]) -> dict[str, MethodSummary]:
    return {s.method: s for s in summaries}


def _better_verdict(claim: str, comparison: Comparison, evidence: str, rule: str = BETTER_RULE) -> Verdict:
    if comparison.better:
        outcome = SUPPORTED
    elif comparison.worse:
        outcome = CONTRADICTED
    else:
        outcome = NOT_SUPPORTED
    return Verdict(claim, outcome, rule, evidence)


def _all_better(claim: str, rule: str, comparisons: dict[str, Comparison], prefix: str = "") -> Verdict:
    """Supported when every comparison is ``better``; contradicted when one is ``worse``."""
    evidence = prefix + "; ".join(f"{name}: {c.text()}" for name, c in comparisons.items())
    if comparisons and all(c.better for c in comparisons.values()):
        return Verdict(claim, SUPPORTED, rule, evidence)
    if any(c.worse for c in comparisons.values()):
        return Verdict(claim, CONTRADICTED, rule, evidence)
    return Verdict(claim, NOT_SUPPORTED, rule, evidence)


def _left_random(summaries: list[MethodSummary]) -> bool:
    return max(s.final.value for s in summaries) > LEFT_RANDOM_CATCH


@dataclass(frozen=True)
class Context:
    """What a claim check needs beside the rows: the experiment and its budgets."""

    experiment: Experiment
    rows: list[dict[str, Any]]
    summaries: list[MethodSummary]

    @property
    def paper_epochs(self) -> int:
        """The paper budget's epochs of the experiment."""
        return self.experiment.budgets["paper"].epochs

    def absent(self) -> list[str]:
        """The methods the experiment declares (its built-in ones) that have no results yet.

        A campaign may run an experiment method by method (``--only``); the folder's config
        then names only what ran, so the declaration is read from the registry.
        """
        present = {x.method for x in self.summaries}
        declared = EXPERIMENTS.get(self.experiment.name, self.experiment)
        return [m.name for m in declared.methods if m.name not in present]


def _soc_faster(claim: str, soc: MethodSummary, flat: MethodSummary, label: str = "") -> Verdict:
    rule = f"SoC's mean score over epochs better than flat's ({BETTER_RULE}); tested once a method has left random play"
    few = _few_seeds(claim, rule, soc, flat)
    if few:
        return few
    evidence = f"{label}mean score over epochs SoC vs flat {compare(soc.seed_auc, flat.seed_auc).text()}"
    evidence += f"; final SoC {soc.final.text()}, flat {flat.final.text()}"
    if not _left_random([soc, flat]):
        return Verdict(
            claim, NOT_TESTED, rule, f"neither has left random play (final > {LEFT_RANDOM_CATCH}): {evidence}"
        )
    return _better_verdict(claim, compare(soc.seed_auc, flat.seed_auc), evidence, rule)


def _catch_soc_vs_flat(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    soc, flat = m.get("soc"), m.get("flat")
    if soc is None or flat is None:
        return _missing(claims, "a method is missing")
    out = [_soc_faster(claims[0], soc, flat)]
    if len(claims) > 1:
        out.append(_flat_random_soc_converged(claims[1], ctx, soc, flat))
    return out


CONVERGED_BY = 200
"""Catch 84: the epoch by which the paper's SoC has converged."""


def _flat_random_soc_converged(claim: str, ctx: Context, soc: MethodSummary, flat: MethodSummary) -> Verdict:
    rule = (
        f"over >= 800 epochs flat's final CI stays below {LEFT_RANDOM_CATCH} (random play is about -0.95), and "
        f"SoC's per-seed gain from epochs {CONVERGED_BY - 9}-{CONVERGED_BY} to the last 10 has a CI below "
        f"{CONVERGED_MARGIN} with epochs {CONVERGED_BY - 9}-{CONVERGED_BY} above {LEFT_RANDOM_CATCH}"
    )
    few = _few_seeds(claim, rule, soc, flat)
    if few:
        return few
    epochs = min(soc.epochs, flat.epochs)
    if epochs < 800:
        return Verdict(claim, NOT_TESTED, rule, f"{epochs} epochs run, the claim is about 800")
    table = curves(ctx.rows)["soc"]
    window = st.per_seed_final(table[:, :CONVERGED_BY])
    gain = st.interval(soc.seed_final - window)
    at_window = st.interval(window)
    flat_random = flat.final.has_ci and flat.final.high < LEFT_RANDOM_CATCH
    converged = gain.has_ci and gain.high < CONVERGED_MARGIN and at_window.low > LEFT_RANDOM_CATCH
    evidence = (
        f"flat final {flat.final.text()}; SoC at epochs {CONVERGED_BY - 9}-{CONVERGED_BY} {at_window.text()}, "
        f"gain to the last 10 {gain.text()}"
    )
    if flat_random and converged:
        return Verdict(claim, SUPPORTED, rule, evidence)
    if flat.final.has_ci and flat.final.low > LEFT_RANDOM_CATCH:
        return Verdict(claim, CONTRADICTED, rule, evidence + " (flat has left random play)")
    return Verdict(claim, NOT_SUPPORTED, rule, evidence)


def _reading_pairs(agents: tuple[str, ...]) -> dict[str, tuple[str, str]]:
    """``"<agent> <second> vs <first>"`` -> the two methods, for the readings of :data:`OPTIMIZER_READINGS`."""
    first, second = OPTIMIZER_READINGS
    return {f"{agent} {second} vs {first}": (f"{agent}_{second}", f"{agent}_{first}") for agent in agents}


def _optimizer(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    readings = tuple(OPTIMIZER_READINGS)
    if any(f"{a}_{r}" not in m for a in ("soc", "flat") for r in readings):
        return _missing(claims, "an (agent, reading) pair is missing")
    out = [_differs(claims[0], ctx, _reading_pairs(("soc", "flat")), "auc")]
    if len(claims) > 1:
        per_reading = [_soc_faster(claims[1], m[f"soc_{r}"], m[f"flat_{r}"], f"{r}: ") for r in readings]
        outcomes = {v.outcome for v in per_reading}
        outcome = next(o for o in (NOT_TESTED, CONTRADICTED, NOT_SUPPORTED, SUPPORTED) if o in outcomes)
        out.append(
            Verdict(
                claims[1],
                outcome,
                per_reading[0].rule + ", for each reading",
                " | ".join(v.evidence for v in per_reading),
            )
        )
    return out


def _differs(claim: str, ctx: Context, pairs: dict[str, tuple[str, str]], measure: str) -> Verdict:
    """Supported when, for some pair (A, B), A's per-seed ``measure`` ("auc" or "final") is better or worse than B's."""
    rule = f"for some pair, one side's {'mean score over epochs' if measure == 'auc' else 'final score'} better than "
    rule += f"the other's ({BETTER_RULE})"
    m = _by_name(ctx.summaries)
    missing = [name for pair in pairs.values() for name in pair if name not in m]
    if missing:
        return Verdict(claim, NOT_TESTED, rule, f"missing methods {missing}")
    few = _few_seeds(claim, rule, *(m[name] for pair in pairs.values() for name in pair))
    if few:
        return few
    values = {name: getattr(m[name], f"seed_{measure}") for pair in pairs.values() for name in pair}
    comparisons = {label: compare(values[a], values[b]) for label, (a, b) in pairs.items()}
    evidence = "; ".join(f"{label}: {c.text()}" for label, c in comparisons.items())
    differs = any(c.better or c.worse for c in comparisons.values())
    return Verdict(claim, SUPPORTED if differs else NOT_SUPPORTED, rule, evidence)


def _asi_clock(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    asis = sorted({int(m.params["asi"]) for m in ctx.experiment.methods})
    pairs = {f"asi {a} env_steps vs decisions": (f"asi={a},env_steps", f"asi={a},decisions") for a in asis}
    return [_differs(claim, ctx, pairs, "auc")]


def _transfer_readings(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    pairs = {
        f"{w} frozen vs keep_learning": (f"{w},frozen", f"{w},keep_learning") for w in ("ghosts", "fruits", "both")
    }
    return [_differs(claim, ctx, pairs, "final")]


def _pac_boy_optimizer(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    return [_differs(claim, ctx, _reading_pairs(("dqn_clipped", "dqn_scaled")), "auc")]


def _sweep_values(s: list[MethodSummary], key: str) -> list[tuple[float, MethodSummary]]:
    return sorted(((x.params[key], x) for x in s if key in x.params), key=lambda t: t[0])


def _comm_reward(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    values = dict(_sweep_values(ctx.summaries, "comm_reward"))
    if not {0.0, 0.1, 2.0} <= set(values):
        return _missing(claims, "0, 0.1 and 2 are not all in the results")
    best = values[0.1]
    absent = ", ".join(ctx.absent())
    rule_drop = f"0.1's final score better than 0's and than 2's ({BETTER_RULE}); tested once 0.1 has left random play"
    rule_best = f"0.1's final score better than every other value's ({BETTER_RULE})"
    out = []
    for claim, rule, others in (
        (claims[0], rule_drop, (0.0, 2.0)),
        (claims[1], rule_best, tuple(v for v in values if v != 0.1)),
    ):
        few = _few_seeds(claim, rule, best, *(values[v] for v in others))
        if few:
            out.append(few)
            continue
        comparisons = {f"0.1 vs {v:g}": compare(best.seed_final, values[v].seed_final) for v in others}
        if claim == claims[1] and absent:  # "the best" is judged against every declared value
            evidence = "; ".join(f"{k}: {c.text()}" for k, c in comparisons.items())
            out.append(Verdict(claim, NOT_TESTED, rule, f"not in the results: {absent}; so far {evidence}"))
            continue
        if best.final.value <= LEFT_RANDOM_CATCH:
            evidence = "; ".join(f"{k}: {c.text()}" for k, c in comparisons.items())
            out.append(Verdict(claim, NOT_TESTED, rule, f"0.1 has not left random play: {evidence}"))
        else:
            out.append(_all_better(claim, rule, comparisons))
    return out


def _asi(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    values = _sweep_values(ctx.summaries, "asi")
    rule = (
        f"with the best interval B by final score: the smallest interval's mean score over epochs worse than B's, "
        f"and the largest interval's final score worse than B's ({BETTER_RULE})"
    )
    if len(values) < 3:
        return [Verdict(claim, NOT_TESTED, rule, "fewer than 3 intervals")]
    absent = ", ".join(ctx.absent())
    if absent:  # the sweep's ends and its best are those of every declared interval
        return [Verdict(claim, NOT_TESTED, rule, f"not in the results: {absent}")]
    few = _few_seeds(claim, rule, *(x for _, x in values))
    if few:
        return [few]
    (best_asi, best) = max(values, key=lambda t: t[1].final.value)
    (low_asi, low), (high_asi, high) = values[0], values[-1]
    slow = compare(low.seed_auc, best.seed_auc)
    rare = compare(high.seed_final, best.seed_final)
    evidence = (
        f"best asi {best_asi:g}; asi {low_asi:g} vs {best_asi:g} mean over epochs {slow.text()}; "
        f"asi {high_asi:g} vs {best_asi:g} final {rare.text()}"
    )
    if best.final.value <= LEFT_RANDOM_CATCH:
        return [Verdict(claim, NOT_TESTED, rule, f"no interval has left random play: {evidence}")]
    if best_asi in (low_asi, high_asi):
        return [
            Verdict(
                claim,
                CONTRADICTED if (slow.testable and rare.testable) else NOT_SUPPORTED,
                rule,
                f"the best interval is at an end of the sweep: {evidence}",
            )
        ]
    ok = slow.worse and rare.worse
    return [Verdict(claim, SUPPORTED if ok else NOT_SUPPORTED, rule, evidence)]


def _penalty(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    values = _sweep_values(ctx.summaries, "comm_penalty")
    rule = (
        f"some penalty's communication probability has a CI below half of the unpenalised run's, with a final "
        f"score CI at or above {NEAR_OPTIMAL_CATCH} and not worse than the unpenalised run's ({BETTER_RULE}); "
        f"tested once the unpenalised run is near-optimal"
    )
    if not values or values[0][0] != 0.0:
        return [Verdict(claim, NOT_TESTED, rule, "no run without penalty")]
    few = _few_seeds(claim, rule, *(x for _, x in values))
    if few:
        return [few]
    base = values[0][1]
    texts, good = [], []
    for value, x in values:
        comm = x.comm_prob or Interval(math.nan, math.nan, math.nan, 0)
        texts.append(f"penalty {value:g}: final {x.final.text()}, comm prob {comm.text()}")
        if value == 0.0 or base.comm_prob is None:
            continue
        kept = x.final.has_ci and x.final.low >= NEAR_OPTIMAL_CATCH and not compare(x.seed_final, base.seed_final).worse
        if comm.has_ci and comm.high < 0.5 * base.comm_prob.value and kept:
            good.append(value)
    evidence = "; ".join(texts)
    if base.final.value < NEAR_OPTIMAL_CATCH:
        return [Verdict(claim, NOT_TESTED, rule, f"the unpenalised run is not near-optimal: {evidence}")]
    return [Verdict(claim, SUPPORTED if good else NOT_SUPPORTED, rule, evidence)]


PAC_BOY_STEP_CAP = 300
"""Pac-Boy's truncation (``PacBoyConfig.max_steps``): episodes of both DQNs at the cap tell nothing about steps."""
NEAR_BOUND = 0.9
"""Pac-Boy: "very close to the upper bound" means a score of at least this share of it."""


def _pac_boy(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    soc = m.get("soc")
    if soc is None or soc.upper_bound is None:
        return _missing(claims, "no SoC results")
    out: list[Verdict] = []
    # 1. SoC near the upper bound, per seed
    rule = f"SoC's per-seed final score / upper bound has a CI at or above {NEAR_BOUND}, at the paper's epochs"
    upper_table = curves(ctx.rows, "upper_bound")["soc"]
    ratio = st.interval(soc.seed_final / st.per_seed_final(upper_table))
    evidence = f"SoC final {soc.final.text(1)}, upper bound {soc.upper_bound.text(1)}, ratio {ratio.text()}"
    few = _few_seeds(claims[0], rule, soc)
    if few:
        out.append(few)
    elif soc.epochs < ctx.paper_epochs:
        out.append(Verdict(claims[0], NOT_TESTED, rule, f"{soc.epochs} of {ctx.paper_epochs} epochs: {evidence}"))
    elif ratio.low >= NEAR_BOUND:
        out.append(Verdict(claims[0], SUPPORTED, rule, evidence))
    else:
        out.append(Verdict(claims[0], CONTRADICTED if ratio.high < NEAR_BOUND else NOT_SUPPORTED, rule, evidence))
    others = [x for x in ctx.summaries if x.method != "soc"]
    absent = ", ".join(ctx.absent())
    # 2. SoC beats every baseline by far: non-overlapping CIs of the final score
    out.append(_soc_beats_all(claims[1], soc, others, absent))
    # 3. linear slowest
    rule = f"every other method's mean score over epochs better than linear's ({BETTER_RULE})"
    if absent:
        out.append(Verdict(claims[2], NOT_TESTED, rule, f"not in the results: {absent}"))
    else:
        rest = [x for x in ctx.summaries if x.method != "linear"]
        few = _few_seeds(claims[2], rule, m["linear"], *rest)
        out.append(
            few
            or _all_better(
                claims[2], rule, {f"{x.method} vs linear": compare(x.seed_auc, m["linear"].seed_auc) for x in rest}
            )
        )
    # 4. the DQNs: similar scores, DQN-scaled far more steps
    if "dqn_clipped" in m and "dqn_scaled" in m:
        out.append(_dqn_policies(claims[3], ctx, m["dqn_clipped"], m["dqn_scaled"]))
    else:
        out.append(Verdict(claims[3], NOT_TESTED, "-", "DQN-clipped and DQN-scaled are not both in the results"))
    return out


def _soc_beats_all(claim: str, soc: MethodSummary, others: list[MethodSummary], absent: str) -> Verdict:
    """Pac-Boy's claim 2; ``absent``: the declared baselines without results (the claim waits for them)."""
    rule = "SoC's final-score CI wholly above every baseline's"
    few = _few_seeds(claim, rule, soc, *others)
    if few:
        return few
    comparisons = {x.method: compare(soc.seed_final, x.seed_final) for x in others}
    evidence = "; ".join(f"SoC vs {k}: {c.text(1)}" for k, c in comparisons.items())
    if absent:
        return Verdict(claim, NOT_TESTED, rule, f"not in the results: {absent}; so far {evidence or 'nothing'}")
    ok = bool(others) and all(c.a.above(c.b) for c in comparisons.values())
    worse = any(c.worse for c in comparisons.values())
    return Verdict(claim, SUPPORTED if ok else CONTRADICTED if worse else NOT_SUPPORTED, rule, evidence)


def _dqn_policies(claim: str, ctx: Context, clipped: MethodSummary, scaled: MethodSummary) -> Verdict:
    rule = (
        f"the CI of the final-score difference lies within +-{SIMILAR_SHARE:.0%} of the larger score, and "
        f"DQN-scaled's final steps per episode at least {FAR_MORE}x and better than DQN-clipped's ({BETTER_RULE}); "
        f"tested at the paper's epochs, with episodes below the {PAC_BOY_STEP_CAP}-step cap"
    )
    few = _few_seeds(claim, rule, clipped, scaled)
    if few:
        return few
    gap = st.difference(scaled.seed_final, clipped.seed_final)
    margin = SIMILAR_SHARE * max(abs(clipped.final.value), abs(scaled.final.value), 1.0)
    steps = compare(scaled.seed_steps, clipped.seed_steps)
    evidence = (
        f"final clipped {clipped.final.text(1)}, scaled {scaled.final.text(1)}, difference {gap.text(1)} "
        f"(margin {margin:.1f}); steps per episode scaled vs clipped {steps.text(0)}"
    )
    epochs = min(clipped.epochs, scaled.epochs)
    if epochs < ctx.paper_epochs:
        return Verdict(claim, NOT_TESTED, rule, f"{epochs} of {ctx.paper_epochs} epochs: {evidence}")
    if min(clipped.steps.value, scaled.steps.value) >= PAC_BOY_STEP_CAP - 1:
        return Verdict(claim, NOT_TESTED, rule, f"both DQNs' episodes end at the step cap: {evidence}")
    similar = gap.has_ci and -margin <= gap.low and gap.high <= margin
    far = steps.better and scaled.steps.value >= FAR_MORE * clipped.steps.value
    return Verdict(claim, SUPPORTED if similar and far else NOT_SUPPORTED, rule, evidence)


def _transfer(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    first = {k: v[:, 0] for k, v in curves(ctx.rows).items()}
    rule = f"every pre-trained variant's first-epoch score better than no pre-training's ({BETTER_RULE})"
    if "none" not in first or len(first) < 2:
        return [Verdict(claim, NOT_TESTED, rule, "no baseline run or no pre-trained run")]
    few = _few_seeds(claim, rule, *ctx.summaries)
    if few:
        return [few]
    comparisons = {f"{k} vs none": compare(v, first["none"]) for k, v in first.items() if k != "none"}
    return [_all_better(claim, rule, comparisons, "first epoch: ")]


# -- the small examples (fruit collection, falling fruit) ------------------------------------------


def _fruit1(ctx: Context) -> list[Verdict]:
    (claim,) = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    if not {"flat", "axes"} <= set(m):
        return _missing((claim,), "a method is missing")
    rule = f"the axes agents' mean steps per episode over epochs fewer than the flat agent's ({BETTER_RULE})"
    few = _few_seeds(claim, rule, m["flat"], m["axes"])
    if few:
        return [few]
    steps = curves(ctx.rows, "steps_per_episode")
    flat, axes = st.per_seed_auc(steps["flat"]), st.per_seed_auc(steps["axes"])
    comparison = compare(-axes, -flat)  # fewer steps is better
    evidence = (
        f"mean steps per episode over epochs axes {st.interval(axes).text(1)} vs flat {st.interval(flat).text(1)}, "
        f"P(axes fewer) {comparison.improvement.text()}"
    )
    return [_better_verdict(claim, comparison, evidence, rule)]


def _fruit5(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    if not {"flat_linear", "soc_sum", "soc_max"} <= set(m):
        return _missing(claims, "a method is missing")
    out = []
    for claim, method in ((claims[0], "soc_sum"), (claims[1], "soc_max")):
        rule = f"{method}'s mean share of completed episodes over epochs better than flat_linear's ({BETTER_RULE})"
        few = _few_seeds(claim, rule, m[method], m["flat_linear"])
        comparison = compare(m[method].seed_auc, m["flat_linear"].seed_auc)
        out.append(few or _better_verdict(claim, comparison, f"{method} vs flat_linear {comparison.text()}", rule))
    # the max aggregator goes for the closest fruit: fewer final steps than sum, within 1.5x of optimal
    claim = claims[2]
    rule = f"soc_max's final steps per episode fewer than soc_sum's ({BETTER_RULE}) and within 1.5x of optimal"
    few = _few_seeds(claim, rule, m["soc_max"], m["soc_sum"])
    if few:
        return [*out, few]
    optimal = curves(ctx.rows, "optimal_steps")
    opt = st.interval(st.per_seed_final(optimal["soc_max"])) if "soc_max" in optimal else None
    comparison = compare(-m["soc_max"].seed_steps, -m["soc_sum"].seed_steps)
    evidence = (
        f"final steps per episode soc_max {m['soc_max'].steps.text(1)} vs soc_sum {m['soc_sum'].steps.text(1)}, "
        f"P(max fewer) {comparison.improvement.text()}, optimal {opt.text(1) if opt else '-'}"
    )
    close = opt is not None and m["soc_max"].steps.value <= 1.5 * opt.value
    outcome = SUPPORTED if comparison.better and close else CONTRADICTED if comparison.worse else NOT_SUPPORTED
    return [*out, Verdict(claim, outcome, rule, evidence)]


EQUIVALENT_SCORE = 0.05
"""Falling fruit: two scores are "as good" when the CI of their difference lies within +- this."""
FIXED_POINT_SCORE = 0.9
"""Falling fruit: coordinate descent has found a good fixed point when its final-score CI is at or above this."""


def _falling_fruit(ctx: Context) -> list[Verdict]:
    claims = ctx.experiment.claims
    m = _by_name(ctx.summaries)
    names = ("acyclic_parallel", "acyclic_descent", "cyclic_parallel", "cyclic_descent")
    if not set(names) <= set(m):
        return _missing(claims, "a method is missing")
    rule = f"the CI of acyclic_parallel's final score minus acyclic_descent's lies within +-{EQUIVALENT_SCORE}"
    few = _few_seeds(claims[0], rule, m["acyclic_parallel"], m["acyclic_descent"])
    gap = st.difference(m["acyclic_parallel"].seed_final, m["acyclic_descent"].seed_final)
    evidence = (
        f"final acyclic_parallel {m['acyclic_parallel'].final.text()}, acyclic_descent "
        f"{m['acyclic_descent'].final.text()}, difference {gap.text()}"
    )
    if few:
        out = [few]
    elif -EQUIVALENT_SCORE <= gap.low and gap.high <= EQUIVALENT_SCORE:
        out = [Verdict(claims[0], SUPPORTED, rule, evidence)]
    else:
        out = [Verdict(claims[0], CONTRADICTED if gap.high < -EQUIVALENT_SCORE else NOT_SUPPORTED, rule, evidence)]
    rule = f"cyclic_descent's final-score CI at or above {FIXED_POINT_SCORE}"
    descent = m["cyclic_descent"]
    few = _few_seeds(claims[1], rule, descent)
    evidence = f"final cyclic_descent {descent.final.text()}, cyclic_parallel {m['cyclic_parallel'].final.text()}"
    if few:
        out.append(few)
    else:
        ok = descent.final.low >= FIXED_POINT_SCORE
        out.append(Verdict(claims[1], SUPPORTED if ok else NOT_SUPPORTED, rule, evidence))
    return out


CLAIM_CHECKS: dict[str, Callable[[Context], list[Verdict]]] = {
    "catch24": _catch_soc_vs_flat,
    "catch48": _catch_soc_vs_flat,
    "catch84": _catch_soc_vs_flat,
    "catch24_optimizer": _optimizer,
    "catch_comm_reward": _comm_reward,
    "catch_asi": _asi,
    "catch_comm_penalty": _penalty,
    "catch_asi_clock": _asi_clock,
    "pacboy_transfer_readings": _transfer_readings,
    "pacboy_optimizer": _pac_boy_optimizer,
    "pacboy": _pac_boy,
    "pacboy_transfer": _transfer,
    "fruit1": _fruit1,
    "fruit5": _fruit5,
    "falling_fruit": _falling_fruit,
}
"""The claim check of each experiment."""


def experiment_summaries(experiment: Experiment, rows: list[dict[str, Any]]) -> list[MethodSummary]:
    """:func:`summarise` with the experiment's method order and swept parameters."""
    order = [m.name for m in experiment.methods]
    return summarise(rows, order, {m.name: dict(m.params) for m in experiment.methods})


def check_claims(experiment: Experiment, rows: list[dict[str, Any]]) -> list[Verdict]:
    """A :class:`Verdict` per claim of ``experiment`` from its rows."""
    claims = experiment.claims
    if not rows:
        return _missing(claims, "no results")
    check = CLAIM_CHECKS.get(experiment.name)
    if check is None:
        return _missing(claims, "no check for this experiment")
    verdicts = check(Context(experiment, rows, experiment_summaries(experiment, rows)))
    if [v.claim for v in verdicts] != list(claims):
        raise AssertionError(f"{experiment.name}: the checks answer {len(verdicts)} of {len(claims)} claims")
    return verdicts
