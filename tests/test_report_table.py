"""The README results table says how many seeds each folder holds, not only how many were planned."""

from __future__ import annotations

from baselines.bench.report import _seeds_present


def _rows(counts: dict[str, int]) -> list[dict[str, object]]:
    return [{"method": m, "seed": s, "epoch": 0} for m, n in counts.items() for s in range(n)]


def test_a_finished_folder_shows_its_seeds():
    assert _seeds_present({"seeds": [0, 1, 2]}, _rows({"soc": 3, "flat": 3})) == "3 seeds"


def test_a_campaign_part_way_shows_what_it_has():
    config = {"seeds": [0, 1, 2, 3, 4]}
    assert _seeds_present(config, _rows({"soc": 4, "flat": 3})) == "3-4 of 5 seeds"
    assert _seeds_present(config, _rows({"soc": 3, "flat": 3})) == "3 of 5 seeds"
    assert _seeds_present(config, []) == "0 of 5 seeds"
