"""Packaging promises: the envs import without torch, the core imports only numpy."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import soc_envs

CORE = Path(soc_envs.__file__).parent / "core"


def test_import_without_torch():
    # torch made unimportable: the envs, the flat views and the demo policies still work
    code = (
        "import sys; sys.modules['torch'] = None\n"
        "import soc_envs, gymnasium, soc_envs.policies\n"
        "from soc_envs import catch_v0, pac_boy_v0\n"
        "env = pac_boy_v0.parallel_env(); env.reset(seed=0); env.step({a: 0 for a in env.agents})\n"
        "gymnasium.make('soc_envs/Catch-v0').reset(seed=0)\n"
        "assert sys.modules['torch'] is None\n"
        "print('ok')\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"


def test_core_imports_only_numpy_and_itself():
    allowed = {"numpy", "soc_envs", "__future__", "dataclasses", "collections", "functools", "numbers", "typing"}
    for path in CORE.glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            else:
                continue
            for name in names:
                root = name.split(".")[0]
                assert root in allowed, f"{path.name} imports {name}"
                if root == "soc_envs":
                    assert name.startswith("soc_envs.core"), f"{path.name} imports {name} outside the core"


def test_registration_is_idempotent():
    import gymnasium
    import pettingzoo

    from soc_envs.registration import register_all

    before = (len(gymnasium.registry), len(pettingzoo.parallel_registry), len(pettingzoo.aec_registry))
    register_all()
    after = (len(gymnasium.registry), len(pettingzoo.parallel_registry), len(pettingzoo.aec_registry))
    assert before == after
    assert "soc/catch-v0" in pettingzoo.parallel_registry and "soc/pac-boy-v0" in pettingzoo.aec_registry


def test_demo_prints_every_env(capsys):
    from soc_envs import demo

    demo.main(["--episodes", "2", "--seed", "3"])
    out = capsys.readouterr().out
    for name in ("catch_v0 size=24", "catch_v0 size=48", "catch_v0 size=84", "pac_boy_v0"):
        assert name in out
    assert "upper bound" in out
