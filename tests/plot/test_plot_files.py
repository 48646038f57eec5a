"""``platoonlab.plot.save``: the one call that writes figures, each file whole or not at all."""

from __future__ import annotations

from pathlib import Path

import pytest
from matplotlib.figure import Figure

from platoonlab.errors import InputError
from platoonlab.io.results import atomic_dir
from platoonlab.plot import save
from platoonlab.plot.files import file_name, image_format

PNG = b"\x89PNG\r\n\x1a\n"


def _figure(dpi: float = 120.0) -> Figure:
    fig = Figure(figsize=(2.0, 1.5), dpi=dpi)
    fig.add_subplot().plot([0, 1], [1, 0])
    return fig


def _png_size(path: Path) -> tuple[int, int]:
    """Width and height [px] from the PNG's IHDR chunk."""
    head = path.read_bytes()[:24]
    assert head[:8] == PNG
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def test_one_figure_to_a_file_in_new_folders(tmp_path: Path) -> None:
    out = tmp_path / "a" / "b" / "fig.png"
    assert save(_figure(), out) == [out]
    assert _png_size(out) == (240, 180)  # 2 × 1.5 in at the figure's own 120 dpi
    assert list(out.parent.iterdir()) == [out]  # no temporary left behind


def test_dpi_overrides_the_figures_own(tmp_path: Path) -> None:
    out = tmp_path / "fig.png"
    save(_figure(dpi=120), out, dpi=50)
    assert _png_size(out) == (100, 75)


def test_the_suffix_names_the_format(tmp_path: Path) -> None:
    svg, bare = tmp_path / "fig.svg", tmp_path / "fig"
    save(_figure(), svg)
    save(_figure(), bare)
    assert b"<svg" in svg.read_bytes()[:400]
    assert bare.read_bytes()[:8] == PNG  # no suffix: PNG
    assert image_format(Path("x.PDF")) == "pdf"


def test_an_unknown_suffix_is_refused_before_anything_is_written(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"unknown image format '\.dat' \(matplotlib writes .*png"):
        save(_figure(), tmp_path / "fig.dat")
    with pytest.raises(InputError, match="unknown image format"):
        save({"states": _figure(), "map.dat": _figure()}, tmp_path / "figs")
    assert list(tmp_path.iterdir()) == []
    save({"map.dat": _figure()}, tmp_path, format="png")  # an explicit format wins
    assert (tmp_path / "map.dat").read_bytes()[:8] == PNG


def test_named_figures_into_a_folder(tmp_path: Path) -> None:
    folder = tmp_path / "figs"
    paths = save({"states": _figure(), "map.svg": _figure()}, folder)
    assert paths == [folder / "states.png", folder / "map.svg"]
    assert sorted(p.name for p in folder.iterdir()) == ["map.svg", "states.png"]


def test_staged_in_an_atomic_dir_until_it_commits(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    with atomic_dir(folder) as out:
        paths = save({"states": _figure(), "spacing_error": _figure()}, out)
        assert not (folder / "states.png").exists()  # staged under a temporary name
    assert paths == [folder / "states.png", folder / "spacing_error.png"]
    assert sorted(p.name for p in folder.iterdir()) == ["spacing_error.png", "states.png"]


def _fail_after_saving(folder: Path) -> None:
    with atomic_dir(folder) as out:
        save({"states": _figure()}, out)
        raise RuntimeError("the command failed after drawing")


def test_nothing_is_left_when_the_atomic_dir_fails(tmp_path: Path) -> None:
    folder = tmp_path / "out"
    with pytest.raises(RuntimeError, match="failed after drawing"):
        _fail_after_saving(folder)
    assert not folder.exists()


def test_an_unwritable_target_is_one_input_error(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(InputError, match="cannot write the figure"):
        save(_figure(), blocker / "fig.png")
    with pytest.raises(InputError, match="cannot write the figure"):
        save({"states": _figure()}, blocker)


def test_a_figure_name_is_a_plain_file_name() -> None:
    assert file_name("states") == "states.png"
    assert file_name("map.svg") == "map.svg"
    for bad in ("", "../x", "a/b", ".."):
        with pytest.raises(InputError, match="plain file name"):
            file_name(bad)


def test_one_figure_needs_a_file_not_an_atomic_dir(tmp_path: Path) -> None:
    with (
        atomic_dir(tmp_path / "out") as out,
        pytest.raises(TypeError, match="one figure needs a file path"),
    ):
        save(_figure(), out)
    assert list((tmp_path / "out").iterdir()) == []
