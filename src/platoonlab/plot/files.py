"""Saving figures: the one call that writes image files (``.plot()`` never does).

Every result object's ``.plot()`` returns a :class:`~matplotlib.figure.Figure` (one figure)
or a ``dict`` of them by name (several); :func:`save` writes either. Each file is written
under a temporary name in its folder and renamed when complete, so a reader never sees half
a PNG. Inside a command's :func:`platoonlab.io.results.atomic_dir` the figures are staged in
the folder's transaction instead and appear, with the rest of the output, on its commit.

The resolution is each figure's own (``Figure(dpi=...)``, set by the drawing modules: 120 dpi
for most, 150 for the analysis and design figures) unless ``dpi`` is given. The figures
are built on :class:`~matplotlib.figure.Figure` directly, not through pyplot, so there is
no global figure registry to close them in: they are freed with their last reference.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING

from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.figure import Figure

from platoonlab.errors import InputError

if TYPE_CHECKING:
    from platoonlab.io.results import AtomicDir

Figures = Mapping[str, Figure]
"""Several figures by name: the file name, ``.png`` added when it has no suffix."""

DEFAULT_FORMAT = "png"


def image_format(path: Path) -> str:
    """The format of the image file ``path``: its suffix (``png``, ``pdf``, ``svg``, ...),
    PNG without one. A suffix matplotlib cannot write raises :class:`InputError`, so a
    command can check its output name before the work."""
    fmt = path.suffix.lstrip(".").lower()
    if not fmt:
        return DEFAULT_FORMAT
    known = FigureCanvasBase.get_supported_filetypes()
    if fmt not in known:
        raise InputError(
            f"{path}: unknown image format {path.suffix!r} (matplotlib writes"
            f" {', '.join(sorted(known))})"
        )
    return fmt


def file_name(name: str) -> str:
    """The file name of the figure ``name``: ``states`` -> ``states.png``, ``map.svg`` kept."""
    if not name or Path(name).name != name or name in (".", ".."):
        raise InputError(f"figure name {name!r}: must be a plain file name")
    return name if Path(name).suffix else f"{name}.{DEFAULT_FORMAT}"


def save(
    figures: Figure | Figures,
    target: str | Path | AtomicDir,
    *,
    dpi: float | None = None,
    format: str | None = None,  # savefig's own name for it
) -> list[Path]:
    """Write ``figures`` and return the paths of the files, in order.

    * one :class:`Figure` and a file path: that file (folders created), in the format of
      its suffix (:func:`image_format`);
    * a mapping ``name -> Figure`` and a folder (created): ``folder/<name>`` per figure,
      ``.png`` added to a name without suffix (:func:`file_name`);
    * a mapping and an :class:`~platoonlab.io.results.AtomicDir`: staged in it; the files
      appear when the ``atomic_dir`` block ends without error, and never otherwise.

    ``dpi`` [dots per inch] overrides the figures' own resolution and ``format`` the one of
    the suffix. A file that cannot be written raises :class:`~platoonlab.errors.InputError`
    naming it; nothing half-written is left behind.
    """
    from platoonlab.io.results import AtomicDir

    if isinstance(figures, Figure):
        if isinstance(target, AtomicDir):
            raise TypeError("save: one figure needs a file path; give {name: figure} here")
        path = Path(target)
        _write_atomically(figures, path, format or image_format(path), dpi)
        return [path]
    named = [(file_name(name), fig) for name, fig in figures.items()]
    formats = [format or image_format(Path(name)) for name, _ in named]  # all checked first
    if isinstance(target, AtomicDir):
        for (name, fig), fmt in zip(named, formats, strict=True):
            _write(fig, target.path(name), fmt, dpi)
        return [target.directory / name for name, _ in named]
    folder = Path(target)
    for (name, fig), fmt in zip(named, formats, strict=True):
        _write_atomically(fig, folder / name, fmt, dpi)
    return [folder / name for name, _ in named]


def _write(fig: Figure, path: Path, fmt: str, dpi: float | None) -> None:
    try:
        fig.savefig(path, format=fmt, dpi="figure" if dpi is None else dpi)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the figure: {exc.strerror or exc}") from None


def _write_atomically(fig: Figure, path: Path, fmt: str, dpi: float | None) -> None:
    """``fig`` into ``path``: a temporary file beside it, renamed once complete."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the figure: {exc.strerror or exc}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi="figure" if dpi is None else dpi)
        Path(tmp).chmod(0o644)
        Path(tmp).replace(path)
    except BaseException as exc:  # Ctrl-C included: no temporary is left behind
        with contextlib.suppress(OSError):
            Path(tmp).unlink()
        if isinstance(exc, OSError):
            msg = exc.strerror or exc
            raise InputError(f"{path}: cannot write the figure: {msg}") from None
        raise
