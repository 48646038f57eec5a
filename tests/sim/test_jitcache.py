"""The engine says when it compiles: the cache check and the notice on stderr."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path
from types import ModuleType

import pytest
from numba import njit, types
from simcases import make

from platoonlab.sim import jitcache, simulate

SIG = (types.int64,)


def _load(path: Path, name: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_function_without_disk_cache_is_cached_once_compiled() -> None:
    @njit
    def twice(x: int) -> int:
        return 2 * x

    assert jitcache.cached(twice, SIG) is False
    twice.compile(SIG)
    assert jitcache.cached(twice, SIG) is True


def test_the_disk_cache_entry_is_seen_by_the_next_process(tmp_path: Path) -> None:
    source = tmp_path / "cached_twice.py"
    source.write_text(
        "from numba import njit\n\n\n@njit(cache=True)\ndef twice(x):\n    return 2 * x\n",
        encoding="utf-8",
    )
    first = _load(source, "platoonlab_test_cached_a").twice
    assert jitcache.cached(first, SIG) is False
    first.compile(SIG)  # writes the entry under tmp_path/__pycache__
    # a new dispatcher of the same source, as in a later process, with nothing in memory
    later = _load(source, "platoonlab_test_cached_b").twice
    assert not later.overloads
    assert jitcache.cached(later, SIG) is True
    assert jitcache.cached(later, (types.float64,)) is False


def test_notice_only_when_not_cached(capsys: pytest.CaptureFixture[str]) -> None:
    with jitcache.announce("the test kernel", is_cached=True):
        pass
    assert capsys.readouterr().err == ""
    with jitcache.announce("the test kernel", is_cached=False):
        pass
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("platoonlab: compiling the simulation engine once (the test kernel")
    assert "cached for later runs" in err
    with jitcache.quiet(), jitcache.announce("the test kernel", is_cached=False):
        pass
    assert capsys.readouterr().err == ""


def test_notice_after_a_while_when_the_cache_cannot_be_asked(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(jitcache, "SLOW_AFTER", 0.01)
    err = ""
    with jitcache.announce("the test kernel", is_cached=None):
        deadline = time.monotonic() + 30.0
        while "compiling" not in err and time.monotonic() < deadline:
            time.sleep(0.02)
            err += capsys.readouterr().err
    assert "platoonlab: compiling the simulation engine once (the test kernel" in err


def test_simulate_announces_a_kernel_missing_from_the_cache(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    config = make({"sim.duration": 1.0})
    simulate(config)  # compiled or loaded: in memory from here on
    capsys.readouterr()
    simulate(config)
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(jitcache, "cached", lambda *_: False)
    simulate(config)
    assert "compiling the simulation engine once (the kernel of the linear law" in (
        capsys.readouterr().err
    )
