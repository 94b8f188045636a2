"""``demoskill library show|plot`` and the library figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from demoskill.cli import main
from demoskill.library import SkillLibrary
from demoskill.viz.library import library_skill_colors, plot_library

from .builders import make_library


@pytest.fixture
def library_dir(tmp_path: Path, seed: int) -> Path:
    make_library(seed, n_tasks=3).save(tmp_path / "lib")
    return tmp_path / "lib"


def test_show_lists_every_skill(library_dir: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(["library", "show", "--library", str(library_dir)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "5 skills, 3 tasks, 6 demonstrations; channels x y z; AR order 1"
    assert lines[1].split() == ["id", "name", "segments", "steps", "demos", "tasks", "frames"]
    blank = lines.index("")
    rows = [line.split() for line in lines[2:blank]]
    assert [r[0] for r in rows] == ["0", "1", "2", "3", "4"]
    # skill 0: task0's first skill plus skill 1 of task1 and task2 (twice per demo)
    assert rows[0] == ["0", "skill0", "10", "114", "6", "task0,task1,task2", "cup:2", "plate:8"]
    assert rows[2][-1] == "-"  # skill 2 was never given a frame
    assert rows[3][4:6] == ["2", "task1"]
    # then the tasks: given as segmentations, they have no DMPs
    assert lines[blank + 1].split() == ["task", "demos", "segments", "skills", "frames", "DMPs"]
    tasks = [line.split() for line in lines[blank + 2 :]]
    assert [t[0] for t in tasks] == ["task0", "task1", "task2"]
    assert all(t[-1] == "-" for t in tasks)


def test_show_reports_a_damaged_library(library_dir: Path, capsys) -> None:
    (library_dir / "manifest.json").write_text('{"schema_version": 1, "format"')
    assert main(["library", "show", "--library", str(library_dir)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(library_dir / "manifest.json") in err and "JSON" in err


def test_plot_writes_a_png(library_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "fig" / "lib.png"
    assert main(["library", "plot", "--library", str(library_dir), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {out}" in capsys.readouterr().out
    assert main(["library", "plot", "--library", str(library_dir)]) == 0
    assert (library_dir / "library.png").stat().st_size > 1000
    # the figure beside the library harms nothing: it loads as before
    loaded = SkillLibrary.load(library_dir)
    assert loaded.skill_ids == (0, 1, 2, 3, 4)
    assert [t.name for t in loaded.tasks] == ["task0", "task1", "task2"]


def test_bad_paths_are_one_line_errors(library_dir: Path, tmp_path: Path, capsys) -> None:
    not_a_folder = tmp_path / "lib.txt"
    not_a_folder.write_text("x")
    assert main(["library", "show", "--library", str(not_a_folder)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert (
        line
        == f"demoskill library: error: {not_a_folder}: not a directory; a skill library is a folder"
    )
    # an unknown image format fails before anything is read or written
    out = tmp_path / "lib.bmp"
    assert main(["library", "plot", "--library", str(library_dir), "--out", str(out)]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    assert f"{out}: cannot write a figure as 'bmp'; use one of" in line and "png" in line
    assert not out.exists()
    # an output path whose folder is a file
    assert (
        main(
            ["library", "plot", "--library", str(library_dir), "--out", str(not_a_folder / "f.png")]
        )
        == 2
    )
    (line,) = capsys.readouterr().err.splitlines()
    assert line.startswith(f"demoskill library: error: {not_a_folder / 'f.png'}: cannot write here")


def test_figure_content(seed: int) -> None:
    library = make_library(seed, n_tasks=2)
    fig = plot_library(library)
    ax_skills, ax_tasks = fig.axes
    labels = [t.get_text() for t in ax_skills.get_yticklabels()]
    assert labels == [f"{s.id}: {s.name}" for s in library.skills]
    assert len(ax_tasks.get_yticklabels()) == 4  # 2 tasks x 2 demos
    # total bar length per skill is its number of segments
    widths = np.zeros(len(library))
    for patch in ax_skills.patches:
        widths[round(patch.get_y() + patch.get_height() / 2)] += patch.get_width()
    np.testing.assert_array_equal(widths, [s.n_segments for s in library.skills])
    colors = library_skill_colors(library)
    assert len(set(colors.values())) == len(library)
