"""Loading a user's extension named in a config: ``"package.module:Name"`` or ``"file.py:Name"``.

Every extension point (controllers, leader segments, topologies, channel models) accepts,
besides its registered names, a reference to an object outside platoonlab. A relative file path is
taken from the config file's folder. A file is imported under a stable module name derived
from its absolute path (not ``hash()``, which changes per process), so that Numba's on-disk
cache of a user's compiled law finds its module again in a later process, and so that a
file imported twice (a controller and a segment in the same file) is executed once and
registers its extensions once.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Mapping
from pathlib import Path
from types import ModuleType
from typing import Any

from platoonlab.errors import ConfigError


def is_reference(name: str) -> bool:
    """True when ``name`` points outside the registry (``target:Name``)."""
    return ":" in name


def _import_file(path: Path, field: str) -> ModuleType:
    mod_name = f"platoonlab_user_{hashlib.sha1(str(path).encode()).hexdigest()[:16]}"
    if mod_name in sys.modules:
        return sys.modules[mod_name]
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise ConfigError(f"{field}: cannot import {str(path)!r}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = module
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # a user's module may fail in any way: one line, no traceback
        del sys.modules[mod_name]
        raise ConfigError(f"{field}: importing {str(path)!r} failed: {exc}") from exc
    return module


def load_module(target: str, base_dir: Path | None, field: str) -> ModuleType:
    """Import ``target``: a ``.py`` file (relative to ``base_dir``) or a dotted module name."""
    if target.endswith(".py"):
        path = Path(target)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.is_file():
            raise ConfigError(f"{field}: file {str(path)!r} does not exist")
        return _import_file(path.resolve(), field)
    try:
        return importlib.import_module(target)
    except ImportError as exc:
        raise ConfigError(f"{field}: cannot import module {target!r}: {exc}") from exc


def load_object(reference: str, base_dir: Path | None, field: str) -> Any:
    """The object ``Name`` of ``reference = "target:Name"``; :class:`ConfigError` if none."""
    target, _, name = reference.rpartition(":")
    if not target or not name:
        raise ConfigError(f"{field}: {reference!r} must read 'module:Name' or 'file.py:Name'")
    module = load_module(target, base_dir, field)
    obj = getattr(module, name, None)
    if obj is None:
        raise ConfigError(f"{field}: {target!r} has no {name!r}")
    return obj


def resolve(
    registry: Mapping[str, Any],
    name: str,
    base_dir: Path | None,
    field: str,
    *,
    what: str,
    how: str,
) -> str:
    """The registered name of ``name`` in ``registry``: a known one, or the module a
    ``"file.py:name"`` reference names is imported (it registers ``name``). ``what`` names
    the kind of thing in the errors (``"segment kind"``), ``how`` says how to register one.
    :class:`ConfigError` names ``field``."""
    if name in registry:
        return name
    if not is_reference(name):
        known = ", ".join(sorted(registry))
        raise ConfigError(
            f"{field}: unknown {what} {name!r} (known: {known}, or 'module:name' / 'file.py:name')"
        )
    target, _, short = name.rpartition(":")
    if not target or not short:
        raise ConfigError(f"{field}: {name!r} must read 'module:name' or 'file.py:name'")
    load_module(target, base_dir, field)
    if short not in registry:
        raise ConfigError(
            f"{field}: {target!r} registers no {what} {short!r} (register it with {how})"
        )
    return short
