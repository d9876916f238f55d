"""The trial functions a sweep spec may name: a registry the package and its experiments fill.

A sweep spec is data, not code: its ``trial:`` is the registered name of a trial function
(``summary_trial``) or the ``module:function`` path of a registered one, and anything else is
refused before any module is imported, so a spec cannot make a sweep import and run a module of
its choosing.  The package registers its own trial functions here by path (no import needed to
check a spec); code that defines others registers them with the ``register_trial`` decorator
before it expands a spec (the experiments' runner, ``analysis.common.runner.trial_function``,
registers every trial function it names).

A trial function is called as ``function(scenario, **trial_kwargs)`` and returns a JSON-able dict.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

#: The package's own trial functions: registered name -> "module:function".
PACKAGE_TRIALS = {"summary_trial": "eddy_drake.runs.sweep:summary_trial"}

_paths: set[str] = set(PACKAGE_TRIALS.values())
_names: dict[str, str] = dict(PACKAGE_TRIALS)


def function_path(module: str, name: str) -> str:
    """``"module:name"`` importable by any worker: a script run as ``python -m package.script``
    has ``__name__ == "__main__"``, so its module's real name is taken from its import spec."""
    if module == "__main__":
        spec = getattr(sys.modules.get("__main__"), "__spec__", None)
        if spec is not None and spec.name:
            module = spec.name
    return f"{module}:{name}"


def register_path(path: str, name: str | None = None) -> str:
    """Registers the trial function at ``path`` ("module:function"), also as ``name``."""
    module, _, function = path.partition(":")
    if not module or not function.isidentifier():
        raise ValueError(f"a trial function's path is 'module:function', got {path!r}")
    if name is not None:
        if _names.get(name, path) != path:
            raise ValueError(f"trial name {name!r} is already registered for {_names[name]}")
        _names[name] = path
    _paths.add(path)
    return path


def register_trial(function: Callable | None = None, *, name: str | None = None):
    """Decorator: registers ``function`` as a trial function (``@register_trial`` or
    ``@register_trial(name="short_name")``); returns it unchanged."""

    def register(target: Callable) -> Callable:
        register_path(function_path(target.__module__, target.__qualname__), name)
        return target

    return register if function is None else register(function)


def registered_names() -> list[str]:
    return sorted(_names)


def trial_path(value, error=ValueError) -> str:
    """The "module:function" of the registered trial function ``value`` names (its registered
    name or its path); ``error`` for anything else, before anything is imported."""
    if isinstance(value, str):
        if value in _names:
            return _names[value]
        if value in _paths:
            return value
    raise error(
        f"trial: {value!r} is not a registered trial function (registered: "
        f"{registered_names()}, or the module:function of one; code registers its own with "
        "eddy_drake.runs.trial_registry.register_trial)"
    )
