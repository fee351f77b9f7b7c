"""benchmarks/catch_kernel_profile.py: the timed kernels change nothing, and a quick profile reports every part."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scripts import load_script

pytest.importorskip("numba")
SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "catch_kernel_profile.py"
profile = load_script(SCRIPT, "catch_kernel_profile")


def test_the_timed_kernels_step_the_games_as_the_plain_ones() -> None:
    plain, run_plain = profile.build_env(16, 24)
    timed_env, run_timed = profile.build_env(16, 24)
    timed = profile._Timed(timed_env._kernels)
    timed_env._kernels = timed
    run_plain(60)  # several episodes: end_episodes runs
    run_timed(60)
    assert timed.spent["step_kernel"] > 0 and timed.spent["end_kernel"] > 0
    np.testing.assert_array_equal(plain._ints, timed_env._ints)
    for final in (False, True):
        for mine, theirs in zip(plain._buffers[final], timed_env._buffers[final], strict=True):
            np.testing.assert_array_equal(mine, theirs)


def test_a_quick_profile_reports_every_part(tmp_path: Path) -> None:
    out = tmp_path / "profile.json"
    result = profile.main(["--quick", "--num-envs", "64", "--json", str(out)])
    assert out.read_text().startswith("{")
    for key in ("at_b", "at_1"):
        row = result[key]
        assert all(row[f"{part}_us"] > 0 for part in ("step_kernel", "end_kernel"))
        assert row["total_us"] > 0 and row["steps_per_s"] == pytest.approx(row["num_envs"] / row["total_us"] * 1e6)
    assert result["ratio_to_fill"] == pytest.approx(result["at_b"]["steps_per_s"] / result["fill_screens_per_s"])
    assert result["machine"]["cpu"]


def test_one_game_is_refused() -> None:
    with pytest.raises(SystemExit):
        profile.main(["--quick", "--num-envs", "1"])
