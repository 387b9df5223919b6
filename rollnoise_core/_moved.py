"""Old import paths kept for one release: a module-level ``__getattr__`` that warns
(DeprecationWarning) and returns the name from the module it moved to."""

from __future__ import annotations

import importlib
import warnings


def moved(module: str, names: dict[str, str]):
    """``__getattr__`` for ``module``: each of ``names`` (name -> new module, relative to
    rollnoise_core) is looked up there, with a DeprecationWarning naming the new path."""

    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {module!r} has no attribute {name!r}")
        new = f"rollnoise_core.{names[name]}"
        warnings.warn(
            f"{module}.{name} moved to {new}.{name}; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module(new), name)

    return __getattr__
