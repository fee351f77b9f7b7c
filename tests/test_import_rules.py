"""The import rules of ``soc_envs`` and ``baselines``, each stated once.

Static rules read every ``.py`` file of both packages with ``ast``: every ``import``
and ``from ... import`` at any depth (an import inside a function counts: it runs too),
relative imports resolved, plus ``importlib.import_module("name")`` / ``__import__``
with a literal name. One subprocess checks what ``import soc_envs`` actually loads.

1. ``soc_envs.core`` imports only the standard library, numpy and itself.
2. ``soc_envs`` never imports ``baselines`` (the envs ship without the learners).
3. ``soc_envs`` imports the heavy learning libraries only in ``soc_envs/integrations/``.
4. ``baselines`` imports ``baselines.bench`` only from ``baselines/bench/`` (the learners do not know the benchmark).
5. numba is imported only by kernel modules: ``soc_envs/kernels/`` and ``baselines/**/*_kernels.py``.
   Today only ``soc_envs/kernels/`` imports it; the learners' kernel modules compile
   through ``soc_envs.kernels``.
6. ``import soc_envs`` and its env modules load neither torch (nor the other learning
   libraries) nor numba nor ``baselines``, and stepping an env does not either.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOC_ENVS = ROOT / "soc_envs"
BASELINES = ROOT / "baselines"
HEAVY = ("torch", "stable_baselines3", "torchrl", "tensordict", "ray")
"""Learning libraries (torch and what needs it, ray): only the integration adapters may import them."""


def module_of(path: Path) -> str:
    """The dotted module name of a file of the repository (``soc_envs/core/__init__.py`` -> ``soc_envs.core``)."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_in(source: str, module: str, is_package: bool = False) -> Iterator[tuple[int, str]]:
    """``(line, absolute module name)`` of every import in ``source``, the text of ``module``.

    ``from a import b`` gives ``a`` and ``a.b`` (``b`` may be a submodule: ``from baselines
    import bench`` imports ``baselines.bench``). Relative imports are resolved against
    ``module`` (its own package when ``is_package``, the file being an ``__init__.py``).
    """
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                name = ".".join([*base, *([node.module] if node.module else [])])
            else:
                name = node.module or ""
            if node.module:
                yield node.lineno, name
            for alias in node.names:
                if alias.name != "*":
                    yield node.lineno, f"{name}.{alias.name}"
        elif isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
            function = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
            if function in ("import_module", "__import__") and isinstance(node.args[0].value, str):
                yield node.lineno, node.args[0].value


def imports_of(path: Path) -> Iterator[tuple[int, str]]:
    """:func:`imports_in` of a file of the repository."""
    return imports_in(path.read_text(encoding="utf-8"), module_of(path), path.name == "__init__.py")


def files(folder: Path) -> list[Path]:
    found = sorted(folder.rglob("*.py"))
    assert found, f"no Python files under {folder}"
    return found


def violations(paths: list[Path], forbidden) -> list[str]:
    """``path:line imports name`` for every import for which ``forbidden(path, name)`` holds."""
    return [
        f"{path.relative_to(ROOT)}:{line} imports {name}"
        for path in paths
        for line, name in imports_of(path)
        if forbidden(path, name)
    ]


def root_of(name: str) -> str:
    return name.split(".")[0]


def is_within(name: str, package: str) -> bool:
    return name == package or name.startswith(package + ".")


def test_the_scanner_finds_every_kind_of_import():
    source = (
        "import numpy as np, os.path\n"
        "from . import rng\n"
        "from ..envs import base\n"
        "from baselines import bench\n"
        "def f():\n"
        "    import torch\n"
        "    importlib.import_module('numba')\n"
        "    __import__('ray.rllib')\n"
    )
    names = {name for _, name in imports_in(source, "soc_envs.core.catch")}
    expected = {"numpy", "os.path", "soc_envs.core.rng", "soc_envs.envs", "soc_envs.envs.base", "baselines.bench"}
    assert expected | {"torch", "numba", "ray.rllib"} <= names
    assert {name for _, name in imports_in("from .catch import step", "soc_envs.core", is_package=True)} >= {
        "soc_envs.core.catch"
    }


def test_core_imports_only_the_standard_library_numpy_and_itself():
    def forbidden(_: Path, name: str) -> bool:
        allowed = root_of(name) in sys.stdlib_module_names or root_of(name) == "numpy"
        return not (allowed or is_within(name, "soc_envs.core"))

    assert violations(files(SOC_ENVS / "core"), forbidden) == []


def test_soc_envs_never_imports_baselines():
    assert violations(files(SOC_ENVS), lambda _, name: root_of(name) == "baselines") == []


def test_soc_envs_imports_learning_libraries_only_in_integrations():
    integrations = SOC_ENVS / "integrations"

    def forbidden(path: Path, name: str) -> bool:
        return root_of(name) in HEAVY and integrations not in path.parents

    assert violations(files(SOC_ENVS), forbidden) == []


def test_only_the_benchmark_imports_the_benchmark():
    bench = BASELINES / "bench"

    def forbidden(path: Path, name: str) -> bool:
        return is_within(name, "baselines.bench") and bench not in path.parents

    assert violations(files(BASELINES), forbidden) == []


def test_numba_only_in_kernel_modules():
    kernels = SOC_ENVS / "kernels"

    def forbidden(path: Path, name: str) -> bool:
        return root_of(name) == "numba" and not (kernels in path.parents or path.stem.endswith("_kernels"))

    assert violations(files(SOC_ENVS) + files(BASELINES), forbidden) == []


def test_importing_and_stepping_the_envs_loads_no_torch_numba_or_baselines():
    # what the static rules cannot see: imports made through other packages, or by name at run time
    code = (
        "import sys\n"
        "import soc_envs\n"
        "import soc_envs.catch_v0, soc_envs.pac_boy_v0, soc_envs.policies\n"
        "import gymnasium\n"
        "from soc_envs import catch_v0, pac_boy_v0\n"
        "for env in (catch_v0.parallel_env(), pac_boy_v0.parallel_env()):\n"
        "    env.reset(seed=0); env.step({a: 0 for a in env.agents})\n"
        "gymnasium.make('soc_envs/Catch-v0').reset(seed=0)\n"
        "print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))\n"
    )
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    loaded = set(result.stdout.split())
    assert "soc_envs" in loaded and "numpy" in loaded  # the listing itself works
    assert loaded & {"numba", "baselines", *HEAVY} == set()
