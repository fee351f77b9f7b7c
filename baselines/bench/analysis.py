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


def _catch_soc_vs_flat(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    m = _by_name(s)
    soc, flat = m.get("soc"), m.get("flat")
    if soc is None or flat is None:
        return [(c, "inconclusive: a method is missing") for c in claims]
    margin = soc.auc_std + flat.auc_std
    out = [
        (
            claims[0],
            f"{'supported' if soc.auc > flat.auc + margin else 'not supported'}: "
            f"mean score over epochs SoC {soc.auc:.2f} +- {soc.auc_std:.2f}"
            f" vs flat {flat.auc:.2f} +- {flat.auc_std:.2f}",
        )
    ]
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
    return [(claims[0], f"{'supported' if slow and rare else 'not supported'}: {text}")]


def _penalty(s: list[MethodSummary], claims: tuple[str, ...]) -> list[Verdict]:
    values = _sweep_values(s, "comm_penalty")
    if not values or values[0][0] != 0.0:
        return [(claims[0], "inconclusive: no run without penalty")]
    base = values[0][1]
    good = [
        (v, x)
        for v, x in values[1:]
        if x.comm_prob is not None and x.comm_prob < 0.5 and x.final >= base.final - 0.1 * abs(base.final) - 0.05
    ]
    text = ", ".join(f"penalty {v:g}: final {x.final:.2f}, comm prob {_number(x.comm_prob):.2f}" for v, x in values)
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
    check = CLAIM_CHECKS.get(experiment.name)
    if check is None:
        return [(c, "inconclusive: no check for this experiment") for c in claims]
    return check(experiment_summaries(experiment, rows), claims)
