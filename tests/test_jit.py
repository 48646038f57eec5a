"""The package's compiled code and its disk cache (platoonlab.jit)."""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

from platoonlab import jit

SRC = Path(jit.__file__).resolve().parent


def test_every_module_takes_njit_from_platoonlab_jit() -> None:
    # Numba's own njit would cache a kernel by its file's stamp alone (see platoonlab.jit).
    offenders = []
    for path in SRC.rglob("*.py"):
        if path.name == "jit.py":
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (
                isinstance(node, ast.ImportFrom)
                and node.module == "numba"
                and any(a.name in {"njit", "jit"} for a in node.names)
            ):
                offenders.append(str(path.relative_to(SRC)))
    assert offenders == []


def test_the_stamp_covers_the_stages_the_kernels_inline() -> None:
    files = {name for name, _, _ in jit.package_stamp()}
    for name in ("sim/kernel.py", "step/pipeline.py", "step/stages.py", "comms/kernel.py",
                 "model/limits.py", "control/linear.py", "sensors.py"):  # fmt: skip
        assert name in files


def test_an_edit_of_an_inlined_file_recompiles_its_caller(tmp_path: Path) -> None:
    # A copy of the package where a caller inlines a function of another file: after the
    # other file changes, a new process must compile the caller again (Numba alone would
    # load the stale machine code, the caller's own file being unchanged).
    pkg = tmp_path / "src" / "platoonlab"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "jit.py").write_text((SRC / "jit.py").read_text(encoding="utf-8"))
    (pkg / "callee.py").write_text(
        textwrap.dedent("""
        from platoonlab.jit import njit
        @njit(cache=True, inline="always")
        def value():
            return 1.0
    """)
    )
    (pkg / "caller.py").write_text(
        textwrap.dedent("""
        from platoonlab.jit import njit
        from platoonlab.callee import value
        @njit(cache=True)
        def run():
            return value()
    """)
    )
    probe = "from platoonlab.caller import run; print(run())"
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "src")}
    env.pop("NUMBA_CACHE_DIR", None)

    def out() -> str:
        done = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True,
                              text=True, check=True)  # fmt: skip
        return done.stdout.strip()

    assert out() == "1.0"
    assert out() == "1.0"  # loaded from the cache
    callee = pkg / "callee.py"
    callee.write_text(callee.read_text().replace("return 1.0", "return 2.0"))
    assert out() == "2.0"
