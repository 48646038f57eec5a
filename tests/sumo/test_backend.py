"""A missing SUMO gives one clear line; platoonlab itself does not need SUMO."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

from platoonlab.errors import SimulationError
from platoonlab.sumo import backend


def test_missing_libsumo_is_one_clear_line(monkeypatch: pytest.MonkeyPatch) -> None:
    backend.libsumo.cache_clear()
    monkeypatch.setitem(sys.modules, "libsumo", None)  # makes `import libsumo` fail
    try:
        with pytest.raises(SimulationError) as info:
            backend.libsumo()
    finally:
        backend.libsumo.cache_clear()
    assert str(info.value) == "SUMO is not installed: pip install 'platoonlab[sumo]'"
    assert "\n" not in str(info.value)
    assert info.value.exit_code == 2


def test_import_platoonlab_without_sumo() -> None:
    code = (
        "import sys; sys.modules['libsumo'] = None; sys.modules['sumo'] = None\n"
        "import platoonlab\n"
        "try:\n"
        "    import platoonlab.sumo\n"
        "except platoonlab.PlatoonlabError as exc:\n"
        "    print(exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "SUMO is not installed: pip install 'platoonlab[sumo]'"


def test_sumo_errors_keep_their_first_line() -> None:
    exc = RuntimeError("Error: File 'x.net.xml' is not accessible.\nQuitting (on error).")
    assert backend.first_error_line(exc) == "File 'x.net.xml' is not accessible."


def test_sumo_tests_fail_in_ci_and_skip_elsewhere(monkeypatch: pytest.MonkeyPatch) -> None:
    spec = importlib.util.spec_from_file_location(
        "sumo_conftest", Path(__file__).with_name("conftest.py")
    )
    assert spec is not None
    assert spec.loader is not None
    conftest = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conftest)
    monkeypatch.setattr(conftest, "installed", lambda: False)
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true requires the SUMO extra"):
        conftest.require_sumo()
    monkeypatch.setenv("CI", "false")
    with pytest.raises(pytest.skip.Exception, match=r"SUMO is not installed: pip install"):
        conftest.require_sumo()
