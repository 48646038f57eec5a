"""Run the ``platoonlab`` CLI and check its contract for bad input (issue 12).

The contract: a bad input exits with status 2 and writes exactly one line on stderr,
``platoonlab: <what was wrong>``, with no traceback and no warning; it leaves no output file
behind; and any run exits 0, 1 or 2 (never a traceback, never a hang).

Two ways to run it:

- :func:`run_process`: ``sys.executable -m platoonlab ARGS`` as a subprocess (the real
  thing, with a ``timeout``);
- :func:`run_in_process`: ``platoonlab.cli.main(ARGS)`` with stdout and stderr captured and
  every warning recorded (fast, for Hypothesis-generated inputs).

Both return a :class:`CliRun`; :func:`assert_one_line_error` and :func:`assert_contract`
check it, :func:`files_under` snapshots a folder to show nothing was left in it.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import os
import subprocess
import sys
import tomllib
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

PREFIX = "platoonlab: "
SRC = Path(__file__).resolve().parents[2] / "src"


@dataclass(frozen=True)
class CliRun:
    """One CLI run: exit status, what it printed, and the warnings raised in-process."""

    args: tuple[str, ...]
    code: int
    stdout: str
    stderr: str
    warnings: tuple[str, ...] = field(default=())

    def describe(self) -> str:
        """Everything about the run, for an assertion message."""
        return (
            f"platoonlab {' '.join(self.args)}\nexit {self.code}\n"
            f"--- stdout\n{self.stdout[-2000:]}\n--- stderr\n{self.stderr[-4000:]}\n"
            f"--- warnings\n{self.warnings}"
        )


def run_process(
    args: Sequence[str | os.PathLike[str]],
    *,
    cwd: Path | None = None,
    timeout: float = 300.0,
    env: dict[str, str] | None = None,
) -> CliRun:
    """``python -m platoonlab ARGS`` with this checkout's sources first on the path."""
    argv = tuple(str(a) for a in args)
    full_env = {**os.environ, **(env or {})}
    full_env["PYTHONPATH"] = os.pathsep.join(
        p for p in (str(SRC), full_env.get("PYTHONPATH", "")) if p
    )
    full_env.setdefault("COLUMNS", "120")
    proc = subprocess.run(
        [sys.executable, "-m", "platoonlab", *argv],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=full_env,
        check=False,
    )
    return CliRun(argv, proc.returncode, proc.stdout, proc.stderr)


def run_in_process(args: Sequence[str | os.PathLike[str]]) -> CliRun:
    """``platoonlab.cli.main(ARGS)`` with stdout/stderr captured and warnings recorded.

    ``SystemExit`` (argparse's usage errors) counts as its exit status.
    """
    from platoonlab import cli

    argv = tuple(str(a) for a in args)
    out, err = io.StringIO(), io.StringIO()
    with (
        warnings.catch_warnings(record=True) as caught,
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        warnings.simplefilter("always")
        try:
            code = cli.main(list(argv))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return CliRun(argv, code, out.getvalue(), err.getvalue(), tuple(str(w.message) for w in caught))


def _no_noise(run: CliRun) -> None:
    assert "Traceback" not in run.stderr, run.describe()
    assert "Traceback" not in run.stdout, run.describe()
    assert "Warning" not in run.stderr, run.describe()
    assert not run.warnings, run.describe()


def assert_one_line_error(run: CliRun, *contains: str) -> str:
    """Exit 2, exactly one stderr line ``platoonlab: ...`` holding every ``contains``.

    Returns the message after the prefix.
    """
    _no_noise(run)
    assert run.code == 2, run.describe()
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.describe()
    assert lines[0].startswith(PREFIX), run.describe()
    message = lines[0][len(PREFIX) :]
    for text in contains:
        assert text in message, run.describe()
    return message


def assert_contract(run: CliRun) -> None:
    """Exit 0, 1 or 2, no traceback or warning; exit 2 is one ``platoonlab:`` line."""
    _no_noise(run)
    assert run.code in (0, 1, 2), run.describe()
    if run.code == 2:
        assert_one_line_error(run)


def files_under(path: Path) -> set[Path]:
    """Every file and folder below ``path`` (relative), hidden ones included."""
    if not path.exists():
        return set()
    return {p.relative_to(path) for p in path.rglob("*")}


# --------------------------------------------------------------------------- configs
EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _toml_float(v: float) -> str:
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(v)


def _toml_value(v: object) -> str:
    """Inline TOML for ``v``, inf and nan included (TOML writes them ``inf``, ``nan``)."""
    if isinstance(v, bool):
        text = "true" if v else "false"
    elif isinstance(v, int):
        text = str(v)
    elif isinstance(v, float):
        text = _toml_float(v)
    elif isinstance(v, str):
        text = json.dumps(v, ensure_ascii=False)
    elif isinstance(v, list | tuple):
        text = "[" + ", ".join(_toml_value(x) for x in v) + "]"
    elif isinstance(v, dict):
        items = (
            f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(x)}" for k, x in v.items()
        )
        text = "{ " + ", ".join(items) + " }"
    else:
        raise TypeError(f"cannot write {type(v).__name__} to TOML")
    return text


def to_toml(doc: dict[str, object]) -> str:
    """A TOML document of ``doc`` with one inline table per top-level key."""
    return "".join(
        f"{json.dumps(str(k), ensure_ascii=False)} = {_toml_value(v)}\n" for k, v in doc.items()
    )


def example(name: str) -> dict[str, object]:
    """``examples/<name>`` parsed into a dict (a fresh copy each call)."""
    return tomllib.loads((EXAMPLES / name).read_text(encoding="utf-8"))


def write_config(directory: Path, doc: dict[str, object], name: str = "config.toml") -> Path:
    """Write ``doc`` as TOML into ``directory`` and return the path."""
    path = directory / name
    path.write_text(to_toml(doc), encoding="utf-8")
    return path


def with_value(doc: dict[str, object], path: str, value: object) -> dict[str, object]:
    """A copy of ``doc`` with the dotted ``path`` (``leader.segments[0].value``) set."""
    from platoonlab.config import set_path

    out = copy.deepcopy(doc)
    set_path(out, path, value)
    return out
