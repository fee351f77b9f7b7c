"""Find learners by name: the built-in ones, installed plugins, and ``module:attr`` import paths.

Learners are imported lazily (``soc-bench list`` needs no torch). A learner is named in
one of three ways:

- a built-in name from :data:`LEARNERS` (``"soc_dqn"``, ...);
- an **import path** ``"package.module:Attribute"`` (``soc-bench run ... --method
  mine=my_pkg.learners:MyLearner``), where ``Attribute`` is a
  :class:`~baselines.common.learner.Learner` subclass or a factory returning one;
- a name that an installed package registers under the entry-point group
  :data:`ENTRY_POINT_GROUP` (in its ``pyproject.toml``: ``[project.entry-points."soc_envs.learners"]``
  ``mine = "my_pkg.learners:MyLearner"``).

:func:`check_learner` says, before anything runs, whether what a name resolves to honours
the learner contract, and :func:`check_kwargs` whether it accepts the method's keyword
arguments.
"""

from __future__ import annotations

import importlib
import importlib.metadata
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from baselines.common.learner import Learner

LEARNERS: dict[str, str] = {
    "soc_tabular": "baselines.tabular.soc_pac_boy:SoCTabularPacBoy",
    "linear": "baselines.linear.pac_boy:LinearQPacBoy",
    "linear_catch": "baselines.linear.catch:LinearQCatch",
    "dqn_clipped": "baselines.sb3.dqn:SB3DQNLearner",
    "dqn_scaled": "baselines.sb3.dqn:SB3DQNLearner",
    "soc_dqn": "baselines.dqn.catch:SoCDQNCatch",
    "flat_dqn": "baselines.dqn.catch:FlatDQNCatch",
    "flat_dqn_seeds": "baselines.dqn.stacked.learner:FlatDQNCatchSeeds",
    "fruit_q": "baselines.tabular.small_examples:FruitCollectionQ",
    "falling_fruit_q": "baselines.tabular.small_examples:FallingFruitQ",
}
"""Built-in learner name -> ``module:Class``."""

TORCH_LEARNERS = {"dqn_clipped", "dqn_scaled", "soc_dqn", "flat_dqn", "flat_dqn_seeds"}
"""Built-in learners that take a ``device`` argument."""

HARNESS = "harness"
"""The ``learner`` of a method run through :class:`baselines.bench.harness.Harness` (a loop of its own)."""

ENTRY_POINT_GROUP = "soc_envs.learners"
"""The entry-point group under which installed packages register learners."""

CONTRACT = ("train", "act", "evaluate", "save", "load")
"""The methods every learner has (:class:`baselines.common.learner.Learner`)."""


@dataclass(frozen=True)
class LearnerInfo:
    """Where a learner name comes from (``soc-bench list --learners``)."""

    name: str
    target: str
    """``module:attr``."""
    origin: str
    """``built-in``, ``entry point (package version)`` or ``import path``."""


def _entry_points() -> dict[str, importlib.metadata.EntryPoint]:
    return {ep.name: ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available_learners() -> list[LearnerInfo]:
    """Every learner name that can be used without an import path: built-in, then entry points."""
    out = [LearnerInfo(name, target, "built-in") for name, target in LEARNERS.items()]
    for name, ep in sorted(_entry_points().items()):
        if name in LEARNERS:
            continue  # a built-in name always wins; the entry point is reported as shadowed below
        dist = ep.dist
        package = f"{dist.name} {dist.version}" if dist is not None else "unknown package"
        out.append(LearnerInfo(name, ep.value, f"entry point ({package})"))
    return out


def is_import_path(name: str) -> bool:
    """Whether ``name`` is a ``module:attr`` import path rather than a registered name."""
    return ":" in name


def target_of(name: str) -> str:
    """The ``module:attr`` a learner name resolves to.

    Raises:
        ValueError: the name is neither built-in, nor an entry point, nor an import path.
    """
    if name in LEARNERS:
        return LEARNERS[name]
    if is_import_path(name):
        return name
    points = _entry_points()
    if name in points:
        return points[name].value
    known = sorted(set(LEARNERS) | set(points))
    raise ValueError(f"unknown learner {name!r}; known: {known}, or give an import path 'module:Attribute'")


def _import(target: str) -> Any:
    module_name, _, attribute = target.partition(":")
    if not module_name or not attribute:
        raise ValueError(f"learner import path {target!r} must look like 'package.module:Attribute'")
    try:
        module = importlib.import_module(module_name)
    except ImportError as error:
        raise ValueError(f"learner {target!r}: cannot import module {module_name!r} ({error})") from None
    value: Any = module
    for part in attribute.split("."):
        try:
            value = getattr(value, part)
        except AttributeError:
            raise ValueError(f"learner {target!r}: module {module_name!r} has no attribute {attribute!r}") from None
    return value


def learner_class(name: str) -> Any:
    """The class (or factory) registered under ``name`` (imported on first use).

    Raises:
        ValueError: unknown name, a module that does not import, a missing attribute.
    """
    return _import(target_of(name))


def check_learner(name: str) -> Callable[..., Learner]:
    """What ``name`` resolves to, checked against the learner contract.

    A :class:`~baselines.common.learner.Learner` subclass passes; any other class must have
    every method of :data:`CONTRACT`; a plain function (a factory) passes here and its
    result is checked when it is built (:func:`build_learner`).

    Raises:
        ValueError: as :func:`learner_class`.
        TypeError: not callable, or a class that lacks part of the contract.
    """
    target = learner_class(name)
    if inspect.isclass(target):
        if not issubclass(target, Learner):
            missing = [m for m in CONTRACT if not callable(getattr(target, m, None))]
            if missing:
                raise TypeError(
                    f"learner {name!r} ({target.__module__}.{target.__qualname__}) does not implement the learner "
                    f"contract: no {', '.join(missing)} (see baselines.common.learner.Learner)"
                )
        elif inspect.isabstract(target):
            raise TypeError(f"learner {name!r} is abstract: {sorted(target.__abstractmethods__)} not implemented")
    elif not callable(target):
        raise TypeError(f"learner {name!r} resolves to a {type(target).__name__}, not a class or factory")
    return target


def takes_device(name: str) -> bool:
    """Whether the learner takes a ``device`` keyword (the built-in torch learners, or any that declares one)."""
    if name in TORCH_LEARNERS:
        return True
    if name in LEARNERS:
        return False
    return accepts_keyword(learner_class(name), "device")


def accepts_keyword(target: Any, keyword: str) -> bool:
    """Whether a learner class or factory has a parameter named ``keyword``."""
    try:
        return keyword in inspect.signature(target).parameters
    except (TypeError, ValueError):
        return False


def check_kwargs(name: str, kwargs: dict[str, Any]) -> None:
    """Raise ``TypeError`` naming the keyword arguments the learner's constructor does not accept.

    Constructors with ``**kwargs`` accept every name here (they check their own).
    """
    target = check_learner(name)
    try:
        signature = inspect.signature(target)
    except (TypeError, ValueError):
        return
    parameters = signature.parameters
    if name not in LEARNERS and "env" in kwargs and "env" in parameters:
        raise TypeError(f"learner {name!r}: 'env' is given by the experiment (an EnvSpec), not by its kwargs")
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in parameters.values()):
        return
    extra = {"pretrain"} | ({"variant"} if name in ("dqn_clipped", "dqn_scaled") else set())
    unknown = sorted(set(kwargs) - set(parameters) - extra)
    if unknown:
        raise TypeError(f"learner {name!r} takes no keyword argument(s) {unknown}; it takes {sorted(parameters)}")


def build_learner(
    name: str,
    kwargs: dict[str, Any],
    seed: int,
    device: str = "cpu",
    pretrain_steps: int = 0,
    env: Any = None,
) -> Learner:
    """A fresh learner ``name`` with ``kwargs`` and ``seed``.

    A ``pretrain`` keyword ("ghosts", "fruits" or "both") pre-trains that group for
    ``pretrain_steps`` steps with a random behaviour policy before training starts. A
    plugin learner with an ``env`` keyword gets ``env``, the experiment's
    :class:`~baselines.bench.envs.EnvSpec` (built-in learners take their env settings as
    keyword arguments of their own).

    Raises:
        TypeError: a factory that returned something without the learner contract.
    """
    kwargs = dict(kwargs)
    pretrain = kwargs.pop("pretrain", None)
    if name in ("dqn_clipped", "dqn_scaled"):
        kwargs["variant"] = name
    if takes_device(name):
        kwargs["device"] = device
    target = check_learner(name)
    if env is not None and name not in LEARNERS and accepts_keyword(target, "env"):
        kwargs["env"] = env
    learner = target(seed=seed, **kwargs)
    missing = [m for m in CONTRACT if not callable(getattr(learner, m, None))]
    if missing:
        raise TypeError(f"learner {name!r} built a {type(learner).__name__} without {', '.join(missing)}")
    if pretrain is not None:
        learner.pretrain(pretrain, pretrain_steps)
    return learner


def distribution_of(name: str) -> dict[str, str | None]:
    """The import path of a learner and the installed package (and version) that provides it."""
    target = target_of(name)
    top = target.partition(":")[0].split(".")[0]
    package = version = None
    for dist_name in importlib.metadata.packages_distributions().get(top, []):
        package = dist_name
        try:
            version = importlib.metadata.version(dist_name)
        except importlib.metadata.PackageNotFoundError:
            version = None
        break
    return {"import": target, "package": package, "version": version}
