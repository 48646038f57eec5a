"""The controller registry: ``controller.kind`` in a config names one of its entries.

A controller is a class with a ``kind`` name and a ``Params`` pydantic model (its gains);
it is registered with :func:`register`. Besides the registered names, ``kind`` may name a
class to import, ``"package.module:ClassName"`` or ``"path/to/file.py:ClassName"`` (a
relative path is taken from the config file's folder), so a user adds a controller
without touching platoonlab.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar

from pydantic import BaseModel

from platoonlab import plugins
from platoonlab.errors import ConfigError


class ControllerClass(Protocol):
    """What the registry needs of a controller class."""

    kind: ClassVar[str]
    Params: ClassVar[type[BaseModel]]


_REGISTRY: dict[str, Any] = {}

C = TypeVar("C")


def register(cls: C) -> C:
    """Class decorator: make ``cls`` available as ``controller.kind = cls.kind``."""
    kind = getattr(cls, "kind", None)
    params = getattr(cls, "Params", None)
    if not isinstance(kind, str) or not (
        isinstance(params, type) and issubclass(params, BaseModel)
    ):
        raise TypeError(f"{cls!r} needs a str 'kind' and a pydantic 'Params' model to register")
    _REGISTRY[kind] = cls
    return cls


def known() -> tuple[str, ...]:
    """Names of the registered controllers."""
    _load_builtins()
    return tuple(sorted(_REGISTRY))


def _load_builtins() -> None:
    # Importing the package registers the built-in controllers.
    importlib.import_module("platoonlab.control")


def lookup(kind: str, base_dir: Path | None = None, field: str = "controller.kind") -> Any:
    """Return the controller class named by ``kind``; raise :class:`ConfigError` if none."""
    _load_builtins()
    if kind in _REGISTRY:
        return _REGISTRY[kind]
    if ":" not in kind:
        raise ConfigError(
            f"{field}: unknown controller {kind!r} (known: {', '.join(sorted(_REGISTRY))},"
            " or 'module:Class' / 'file.py:Class')"
        )
    cls = plugins.load_object(kind, base_dir, field)
    params = getattr(cls, "Params", None)
    if not (isinstance(params, type) and issubclass(params, BaseModel)):
        raise ConfigError(f"{field}: {kind!r} has no pydantic 'Params' model")
    return cls
