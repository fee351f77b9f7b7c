"""Read results rows and summarise them: final and area-under-curve scores, the paper's claims."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from baselines.bench.experiments import Experiment


@dataclass
class MethodSummary:
    """One method's numbers over seeds.

    Attributes:
        method: the method name.
        seeds: number of seeds with at least one epoch.
        epochs: epochs of the shortest seed (the curves are compared up to it).
        final: mean over seeds of the last epoch's score; ``final_std`` its spread.
        auc: mean over seeds of the mean score over epochs (area under the curve per epoch).
        steps: mean over seeds of the last epoch's steps per episode.
        upper_bound: mean over seeds of the last epoch's upper bound (Pac-Boy), else None.
        comm_prob: mean over seeds of the last epoch's communication probability, else None.
        params: the swept parameters of the method.
    """

    method: str
    seeds: int
    epochs: int
    final: float
    final_std: float
    auc: float
    auc_std: float
    steps: float
    upper_bound: float | None
    comm_prob: float | None
    params: dict[str, float]


def curves(rows: list[dict[str, Any]], column: str = "score") -> dict[str, np.ndarray]:
    """Per method, ``float[seeds, epochs]`` of ``column`` (truncated to the shortest seed)."""
    by_method: dict[str, dict[int, list[tuple[int, float]]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        value = row.get(column)
        by_method[row["method"]][row["seed"]].append((row["epoch"], math.nan if value is None else float(value)))
    out = {}
    for method, seeds in by_method.items():
        series = [[v for _, v in sorted(points)] for points in seeds.values()]
        length = min(len(s) for s in series)
        out[method] = np.array([s[:length] for s in series], dtype=float)
    return out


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
        s = scores[method]
        last = s[:, -1]
        auc = np.nanmean(s, axis=1)

        def last_mean(table: dict[str, np.ndarray], m: str = method) -> float | None:
            values = table.get(m)
            if values is None or values.size == 0 or np.all(np.isnan(values[:, -1])):
                return None
            return float(np.nanmean(values[:, -1]))

        summaries.append(
            MethodSummary(
                method=method,
                seeds=s.shape[0],
                epochs=s.shape[1],
                final=float(np.nanmean(last)),
                final_std=float(np.nanstd(last)),
                auc=float(np.nanmean(auc)),
                auc_std=float(np.nanstd(auc)),
                steps=last_mean(steps) or math.nan,
                upper_bound=last_mean(upper),
                comm_prob=last_mean(comm),
                params=params.get(method, {}),
            )
        )
    return summaries


Verdict = tuple[str, str]
"""(claim, "supported" / "not supported" / "inconclusive" + the numbers behind it)."""


def _by_name(summaries: list[MethodSummary]) -> dict[str, MethodSummary]:
    return {s.method: s for s in summaries}


LEFT_RANDOM_CATCH = -0.6
"""A Catch final score above this has clearly left random play (about -0.91 at 24 px, lower on larger screens)."""


def _catch_soc_vs_flat(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    m = _by_name(s)
    soc, flat = m.get("soc"), m.get("flat")
    if soc is None or flat is None:
        return [(c, "inconclusive: a method is missing") for c in claims]
    margin = soc.auc_std + flat.auc_std
    numbers = (
        f"mean score over epochs SoC {soc.auc:.2f} +- {soc.auc_std:.2f} vs flat {flat.auc:.2f} +- {flat.auc_std:.2f}"
        f"; final SoC {soc.final:.2f}, flat {flat.final:.2f}"
    )
    if max(soc.final, flat.final) <= LEFT_RANDOM_CATCH:
        verdict = f"inconclusive: neither has left random play (final > {LEFT_RANDOM_CATCH}) at this budget: {numbers}"
    else:
        verdict = f"{'supported' if soc.auc > flat.auc + margin else 'not supported'}: {numbers}"
    out = [(claims[0], verdict)]
    if len(claims) > 1:
        out.append(
            (
                claims[1],
                f"{'consistent' if flat.final < -0.5 else 'not supported'} at this budget "
                f"({flat.epochs} epochs): flat final score {flat.final:.2f} (random play: about -0.9)",
            )
        )
    return out


def _sweep_values(s: list[MethodSummary], key: str) -> list[tuple[float, MethodSummary]]:
    return sorted(((x.params[key], x) for x in s if key in x.params), key=lambda t: t[0])


def _comm_reward(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    values = {v: x for v, x in _sweep_values(s, "comm_reward")}
    if not {0.0, 0.1, 2.0} <= set(values):
        return [(claims[0], "inconclusive: 0, 0.1 and 2 are not all in the results")]
    low, mid, high = values[0.0].final, values[0.1].final, values[2.0].final
    ok = mid > low and mid > high
    numbers = f"final score 0 -> {low:.2f}, 0.1 -> {mid:.2f}, 2 -> {high:.2f}"
    return [(claims[0], f"{'supported' if ok else 'not supported'}: {numbers}")]


def _asi(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    values = _sweep_values(s, "asi")
    if len(values) < 3:
        return [(claims[0], "inconclusive: fewer than 3 intervals")]
    best = max(values, key=lambda t: t[1].final)
    slow = values[0][1].auc < best[1].auc
    rare = values[-1][1].final < best[1].final
    text = ", ".join(f"asi {v:g}: final {x.final:.2f} / mean {x.auc:.2f}" for v, x in values)
    if best[1].final <= LEFT_RANDOM_CATCH:
        return [(claims[0], f"inconclusive: no interval has left random play at this budget: {text}")]
    return [(claims[0], f"{'supported' if slow and rare else 'not supported'}: {text}")]


NEAR_OPTIMAL_CATCH = 0.8
"""A Catch final score at or above this counts as near-optimal (evaluation keeps epsilon 0.05, so 1 is out of reach)."""


def _penalty(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    values = _sweep_values(s, "comm_penalty")
    if not values or values[0][0] != 0.0:
        return [(claims[0], "inconclusive: no run without penalty")]
    base = values[0][1]
    text = ", ".join(f"penalty {v:g}: final {x.final:.2f}, comm prob {_number(x.comm_prob):.2f}" for v, x in values)
    if max(x.final for _, x in values) < NEAR_OPTIMAL_CATCH:
        verdict = f"inconclusive: no run is near-optimal (final >= {NEAR_OPTIMAL_CATCH}) at this budget: {text}"
        return [(claims[0], verdict)]
    # near-optimal with much less communication: a penalised run scoring near-optimally at
    # under half the communication of the run without penalty
    good = [
        (v, x)
        for v, x in values[1:]
        if x.comm_prob is not None
        and base.comm_prob is not None
        and x.comm_prob < 0.5 * base.comm_prob
        and x.final >= NEAR_OPTIMAL_CATCH
    ]
    return [(claims[0], f"{'supported' if good else 'not supported'}: {text}")]


def _number(value: float | None) -> float:
    return math.nan if value is None else value


def _pac_boy(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    m = _by_name(s)
    soc = m.get("soc")
    out: list[Verdict] = []
    if soc is None or soc.upper_bound is None:
        return [(c, "inconclusive: no SoC results") for c in claims]
    ratio = soc.final / soc.upper_bound if soc.upper_bound else math.nan
    verdict = "supported" if ratio >= 0.9 else "not supported"
    numbers = f"SoC final {soc.final:.1f} = {ratio:.0%} of the upper bound {soc.upper_bound:.1f}"
    out.append((claims[0], f"{verdict}: {numbers}"))
    others = [x for x in s if x.method != "soc"]
    beats = all(soc.final > x.final + x.final_std + soc.final_std for x in others)
    finals = ", ".join(f"{x.method} {x.final:.1f}" for x in s)
    out.append((claims[1], f"{'supported' if beats and others else 'not supported'}: final scores {finals}"))
    if "linear" in m and others:
        slowest = min(others, key=lambda x: x.auc).method == "linear"
        aucs = ", ".join(f"{x.method} {x.auc:.1f}" for x in s)
        out.append((claims[2], f"{'supported' if slowest else 'not supported'}: mean score over epochs {aucs}"))
    if "dqn_clipped" in m and "dqn_scaled" in m:
        c, d = m["dqn_clipped"], m["dqn_scaled"]
        similar = abs(c.final - d.final) <= max(c.final_std + d.final_std, 0.1 * max(abs(c.final), abs(d.final), 1.0))
        ok = similar and d.steps > c.steps
        numbers = f"clipped {c.final:.1f} in {c.steps:.0f} steps, scaled {d.final:.1f} in {d.steps:.0f} steps"
        out.append((claims[3], f"{'supported' if ok else 'not supported'}: {numbers}"))
    return out


def _transfer(rows: list[dict[str, Any]], claims: tuple[str, ...]) -> list[Verdict]:
    first = curves(rows)
    if "none" not in first:
        return [(claims[0], "inconclusive: no baseline run")]
    base = float(np.nanmean(first["none"][:, 0]))
    others = {k: float(np.nanmean(v[:, 0])) for k, v in first.items() if k != "none"}
    ok = others and all(v > base for v in others.values())
    text = ", ".join(f"{k} {v:.1f}" for k, v in others.items())
    return [(claims[0], f"{'supported' if ok else 'not supported'}: first-epoch score none {base:.1f} vs {text}")]


CLAIM_CHECKS: dict[str, Callable[..., list[Verdict]]] = {
    "catch24": _catch_soc_vs_flat,
    "catch48": _catch_soc_vs_flat,
    "catch84": _catch_soc_vs_flat,
    "catch_comm_reward": _comm_reward,
    "catch_asi": _asi,
    "catch_comm_penalty": _penalty,
    "pacboy": _pac_boy,
}


# -- the small examples (fruit collection, falling fruit): checks that need whole curves --------------


def _mean_sd(table: np.ndarray) -> tuple[float, float]:
    """Mean over epochs per seed, then mean and spread over seeds."""
    per_seed = np.nanmean(table, axis=1)
    return float(np.nanmean(per_seed)), float(np.nanstd(per_seed))


def _fruit1(rows: list[dict[str, Any]], claims: tuple[str, ...]) -> list[Verdict]:
    steps = curves(rows, "steps_per_episode")
    if not {"flat", "per_fruit", "axes"} <= set(steps):
        return [(c, "inconclusive: a method is missing") for c in claims]
    (flat, flat_sd), (per, per_sd), (axes, axes_sd) = (_mean_sd(steps[m]) for m in ("flat", "per_fruit", "axes"))
    optimal = curves(rows, "optimal_steps")
    best = float(np.nanmean(optimal["axes"])) if "axes" in optimal else math.nan
    faster = axes + axes_sd < flat - flat_sd
    same = abs(per - flat) <= per_sd + flat_sd + 0.5
    return [
        (
            claims[0],
            f"{'supported' if faster else 'not supported'}: mean steps per episode over epochs axes "
            f"{axes:.1f} +- {axes_sd:.1f} (optimal about {best:.1f}) vs flat {flat:.1f} +- {flat_sd:.1f}",
        ),
        (
            claims[1],
            f"{'supported' if same else 'not supported'}: mean steps per episode per_fruit {per:.1f} +- {per_sd:.1f} "
            f"vs flat {flat:.1f} +- {flat_sd:.1f}",
        ),
    ]


def _fruit5(rows: list[dict[str, Any]], claims: tuple[str, ...]) -> list[Verdict]:
    score = curves(rows, "score")
    steps = curves(rows, "steps_per_episode")
    optimal = curves(rows, "optimal_steps")
    if not {"flat_linear", "soc_sum", "soc_max"} <= set(score):
        return [(c, "inconclusive: a method is missing") for c in claims]
    auc = {m: _mean_sd(score[m]) for m in ("flat_linear", "soc_sum", "soc_max")}
    best = max(("soc_sum", "soc_max"), key=lambda m: auc[m][0])
    easier = auc[best][0] - auc[best][1] > auc["flat_linear"][0] + auc["flat_linear"][1]
    final = {m: float(np.nanmean(steps[m][:, -1])) for m in steps if m.startswith("soc_")}
    opt = float(np.nanmean(optimal["soc_max"][:, -1])) if "soc_max" in optimal else math.nan
    closest = final["soc_max"] < final["soc_sum"] and final["soc_max"] <= 1.5 * opt
    aucs = ", ".join(f"{m} {v:.2f} +- {sd:.2f}" for m, (v, sd) in auc.items())
    return [
        (claims[0], f"{'supported' if easier else 'not supported'}: mean share of episodes completed, {aucs}"),
        (
            claims[1],
            f"{'supported' if closest else 'not supported'}: final steps per episode "
            + ", ".join(f"{m} {v:.1f}" for m, v in final.items())
            + f", optimal {opt:.1f}",
        ),
    ]


def _falling_fruit(rows: list[dict[str, Any]], claims: tuple[str, ...]) -> list[Verdict]:
    score = curves(rows, "score")
    names = ("acyclic_parallel", "acyclic_descent", "cyclic_parallel", "cyclic_descent")
    if not set(names) <= set(score):
        return [(c, "inconclusive: a method is missing") for c in claims]
    final = {m: (float(np.nanmean(score[m][:, -1])), float(np.nanstd(score[m][:, -1]))) for m in names}
    auc = {m: _mean_sd(score[m])[0] for m in names}

    def text(m: str) -> str:
        return f"{m} final {final[m][0]:.2f} +- {final[m][1]:.2f} (mean over epochs {auc[m]:.2f})"

    par, desc = final["acyclic_parallel"], final["acyclic_descent"]
    stable = par[0] >= desc[0] - desc[1] - par[1] - 0.02
    c_par, c_desc = final["cyclic_parallel"], final["cyclic_descent"]
    fixed = c_desc[0] >= 0.9
    tail = "; parallel learning did not fail here either" if c_par[0] >= c_desc[0] - c_desc[1] - c_par[1] else ""
    return [
        (
            claims[0],
            f"{'supported' if stable else 'not supported'}: {text('acyclic_parallel')} vs {text('acyclic_descent')}",
        ),
        (
            claims[1],
            f"{'consistent' if fixed else 'not supported'}: {text('cyclic_descent')} vs {text('cyclic_parallel')}"
            f"{tail}",
        ),
    ]


ROW_CLAIM_CHECKS: dict[str, Callable[[list[dict[str, Any]], tuple[str, ...]], list[Verdict]]] = {
    "fruit1": _fruit1,
    "fruit5": _fruit5,
    "falling_fruit": _falling_fruit,
}
"""Claim checks that read the rows themselves (curves of several columns)."""


def experiment_summaries(experiment: Experiment, rows: list[dict[str, Any]]) -> list[MethodSummary]:
    """:func:`summarise` with the experiment's method order and swept parameters."""
    order = [m.name for m in experiment.methods]
    return summarise(rows, order, {m.name: dict(m.params) for m in experiment.methods})


def check_claims(experiment: Experiment, rows: list[dict[str, Any]]) -> list[Verdict]:
    """A verdict line per claim of ``experiment`` from its rows."""
    claims = experiment.claims
    if not rows:
        return [(c, "inconclusive: no results") for c in claims]
    if experiment.name == "pacboy_transfer":
        return _transfer(rows, claims)
    if experiment.name in ROW_CLAIM_CHECKS:
        return ROW_CLAIM_CHECKS[experiment.name](rows, claims)
    check = CLAIM_CHECKS.get(experiment.name)
    if check is None:
        return [(c, "inconclusive: no check for this experiment") for c in claims]
    return check(experiment_summaries(experiment, rows), claims)
