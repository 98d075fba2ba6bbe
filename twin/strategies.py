"""The registry of view strategies by name: what ``acquisition.views`` and ``--views`` accept.

Built in are the seed's steps, each a one-step strategy: ``fvp``, ``vvp``, ``avp``
(:mod:`algorithms.nbv.steps`); this module is the one place that lists them. Other code adds
strategies in-process with :func:`register`, other packages through the entry-point group
:data:`ENTRY_POINT_GROUP` (``phenotwin.strategies``), e.g. in their ``pyproject.toml``::

    [project.entry-points."phenotwin.strategies"]
    spiral = "my_package.views:spiral_strategy"

An entry is a :class:`~algorithms.nbv.strategy.ViewStrategy` or a callable taking the
scenario's :class:`~twin.config.AcquisitionConfig` and returning one. ``views = ["fvp",
"spiral"]`` runs the named strategies one after another, each within its own view budget.

Importing this module is light; entry points are listed by name and loaded only when used.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from importlib import metadata
from typing import TYPE_CHECKING, Union

from twin.errors import ConfigError

if TYPE_CHECKING:
    from algorithms.nbv.strategy import ViewStrategy
    from twin.config import AcquisitionConfig

ENTRY_POINT_GROUP = "phenotwin.strategies"
BUILTIN_STRATEGIES: tuple[str, ...] = ("fvp", "vvp", "avp")
"""The seed's steps, in the seed's order (Figure 3)."""

StrategyEntry = Union["ViewStrategy", Callable[["AcquisitionConfig"], "ViewStrategy"]]
_registered: dict[str, StrategyEntry] = {}


def register(name: str, entry: StrategyEntry, *, replace: bool = False) -> None:
    """Make ``entry`` (a ViewStrategy, or ``AcquisitionConfig -> ViewStrategy``) available as
    ``name``. Refuses to shadow a built-in, or another registration unless ``replace``."""
    if not name or "," in name or name != name.strip():
        raise ConfigError(
            f"strategy name {name!r}: allowed a non-empty name without commas or surrounding spaces"
        )
    if name in BUILTIN_STRATEGIES:
        raise ConfigError(f"strategy {name!r} is built in; choose another name")
    if name in _registered and not replace:
        raise ConfigError(f"strategy {name!r} is already registered; pass replace=True")
    _registered[name] = entry


def unregister(name: str) -> None:
    """Remove an in-process registration (built-ins and entry points stay)."""
    _registered.pop(name, None)


def _entry_points() -> dict[str, metadata.EntryPoint]:
    return {ep.name: ep for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def available_strategies() -> tuple[str, ...]:
    """Every name ``views`` accepts: built-ins, then in-process registrations, then entry
    points of installed packages (names only; nothing is imported)."""
    names = list(BUILTIN_STRATEGIES)
    for n in (*_registered, *_entry_points()):
        if n not in names:
            names.append(n)
    return tuple(names)


def _builtin(name: str) -> ViewStrategy:
    from algorithms.nbv.steps import AdaptiveViewStep, FixedViewStep, VerticalViewStep
    from algorithms.nbv.strategy import ViewStrategy

    steps = {s.name: s for s in (FixedViewStep(), VerticalViewStep(), AdaptiveViewStep())}
    return ViewStrategy((steps[name],))


def make_strategy(name: str, cfg: AcquisitionConfig) -> ViewStrategy:
    """The strategy registered as ``name``, built for ``cfg``."""
    from algorithms.nbv.strategy import ViewStrategy

    if name in BUILTIN_STRATEGIES:
        return _builtin(name)
    entry: object
    if name in _registered:
        entry = _registered[name]
    else:
        eps = _entry_points()
        if name not in eps:
            raise ConfigError(
                f"view strategy {name!r} is unknown; allowed: {', '.join(available_strategies())}"
            )
        try:
            entry = eps[name].load()
        except Exception as exc:  # an installed package's import error, reported as such
            raise ConfigError(
                f"view strategy {name!r} ({eps[name].value}) failed to load: {exc}"
            ) from exc
    strategy = entry if isinstance(entry, ViewStrategy) else entry(cfg)  # type: ignore[operator]
    if not isinstance(strategy, ViewStrategy):
        raise ConfigError(
            f"view strategy {name!r} gave {type(strategy).__name__}; expected an "
            "algorithms.nbv.strategy.ViewStrategy"
        )
    return strategy


def make_strategies(names: Sequence[str], cfg: AcquisitionConfig) -> list[ViewStrategy]:
    """The strategies of ``names``, in order; their step names must not repeat."""
    out = [make_strategy(n, cfg) for n in names]
    steps = [s for strat in out for s in strat.names]
    dup = sorted({s for s in steps if steps.count(s) > 1})
    if dup:
        raise ConfigError(f"views {list(names)} run step {dup[0]!r} twice; each step may run once")
    return out


# The benchmark's strategies (issue 14) register themselves here, so every name is known
# wherever the registry is (the list is written once, in twin.strategies_bench), and at its
# end the trained view policy (issue 15, ppo_policy): the same order whichever is imported first.
import twin.strategies_bench  # noqa: E402,F401
