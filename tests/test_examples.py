"""Every script in examples/ runs, at a tiny budget, as a user would run it (a subprocess)."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HAS_TORCHRL = importlib.util.find_spec("torchrl") is not None
HAS_PUFFERLIB = importlib.util.find_spec("pufferlib") is not None  # installed with --no-deps (see its docs)

# script -> (arguments, a line its output must contain); "{tmp}" is a fresh folder
SMOKE = {
    "random_rollout_gif.py": (["--out", "{tmp}", "--steps", "5"], "pac_boy_random.gif: 6 frames"),
    "render_frames.py": (["{tmp}"], "catch_24.png"),
    "tabular_pac_boy.py": (
        ["--learners", "soc_tabular", "--seeds", "0", "--checkpoints", "2000", "--eval-steps", "600", "--jobs", "1"],
        "mean score / bound",
    ),
    "sb3_dqn_catch.py": (["--smoke"], "SB3 DQN, flat Catch 24x24"),
    "sb3_shared_pac_boy.py": (["--smoke"], "shared PPO on Pac-Boy"),
    "aggregator_comparison.py": (["--smoke"], "majority_vote"),
    "custom_decomposition.py": (["--smoke"], "Passed Parallel API test"),
    "harness_q_catch.py": (["--budget", "smoke", "--out", "{tmp}"], "soc-bench report / compare read it"),
    "torchrl_catch.py": (["--smoke"], "TorchRL DQN, Catch 24x24"),
    "pufferlib_catch.py": (["--smoke"], "PufferLib, Catch 10x10"),
    # one PPO iteration; without ray[rllib] (the main test environment) see test_example_runs
    "rllib_ppo.py": (["--smoke"], "iter   1  env steps"),
}
NOT_SMOKED = {"compare_flat_dqn_sb3.py"}  # writes docs/results/; the learners issue's tests cover its parts
# run at the smoke budget, rerun and killed-and-resumed in tests/test_third_party.py
NOT_SMOKED |= {"third_party_torchrl_vdn.py", "third_party_sb3_ppo_shared.py"}


def test_every_example_is_smoked():
    scripts = {p.name for p in (ROOT / "examples").glob("*.py")}
    assert scripts == set(SMOKE) | NOT_SMOKED


@pytest.mark.parametrize("script", sorted(SMOKE))
def test_example_runs(script, tmp_path):
    if script == "torchrl_catch.py" and not HAS_TORCHRL:
        pytest.skip("torchrl is not installed")
    if script == "pufferlib_catch.py" and not HAS_PUFFERLIB:
        pytest.skip("pufferlib-core is not installed")
    args, expected = SMOKE[script]
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SDL_VIDEODRIVER": "dummy"}
    result = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script), *args],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-4000:]
    if script == "rllib_ppo.py" and (missing := _rllib_import_error()) is not None:
        # it says, in exactly one line, why it cannot run and where the install line is, and exits 0
        assert result.stdout == (
            f"ray[rllib] is not installed ({missing}); see this script's docstring for the install line\n"
        )
        return
    assert expected in result.stdout, result.stdout[-2000:]


def _rllib_import_error() -> str | None:
    """The ImportError that ``import ray, ray.rllib`` raises in a fresh interpreter, or None if it imports."""
    code = "try:\n    import ray, ray.rllib\nexcept ImportError as e:\n    print(e)\nelse:\n    print()\n"
    probe = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, check=True)
    return probe.stdout.strip() or None
