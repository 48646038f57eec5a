"""The controller registry: ``controller.kind`` in a config names one of its entries.

A controller is a class with a ``kind`` name and a ``Params`` pydantic model (its gains);
it is registered with :func:`register`. Besides the registered names, ``kind`` may name a
class to import, ``"package.module:ClassName"`` or ``"path/to/file.py:ClassName"`` (a
relative path is taken from the config file's folder), so a user adds a controller
without touching platoonlab.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any, ClassVar, Protocol, TypeVar

from pydantic import BaseModel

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


def _import_file(path: Path) -> Any:
    # A stable name (not hash(), which changes per process): Numba's on-disk cache of a
    # user law refers to its module by name when a later process loads it.
    mod_name = f"platoonlab_user_{hashlib.sha1(str(path).encode()).hexdigest()[:16]}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"controller.kind: cannot import {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        del sys.modules[mod_name]
        raise ConfigError(f"controller.kind: importing {str(path)!r} failed: {exc}") from exc
    return module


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
    target, _, cls_name = kind.rpartition(":")
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ConfigError(f"{field}: controller file {str(path)!r} does not exist")
        module = _import_file(path.resolve())
    else:
        try:
            module = importlib.import_module(target)
        except ImportError as exc:
            raise ConfigError(f"{field}: cannot import module {target!r}: {exc}") from exc
    cls = getattr(module, cls_name, None)
    if cls is None:
        raise ConfigError(f"{field}: {target!r} has no class {cls_name!r}")
    params = getattr(cls, "Params", None)
    if not (isinstance(params, type) and issubclass(params, BaseModel)):
        raise ConfigError(f"{field}: {kind!r} has no pydantic 'Params' model")
    return cls
