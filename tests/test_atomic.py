"""Atomic writes leave the old file when the write fails."""

from __future__ import annotations

import re

import pytest

from demoskill._atomic import atomic_path, write_bytes_atomic, write_text_atomic
from demoskill.exceptions import DemoskillError, OutputError


def test_failed_write_keeps_old_content_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "kept.txt"
    write_text_atomic(target, "old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("crash")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["kept.txt"]
    write_text_atomic(target, "new")
    assert target.read_text() == "new"


def test_unwritable_targets_raise_output_error_naming_the_file(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(
        OutputError, match="^" + re.escape(f"{blocker / 'out.txt'}: cannot write here")
    ):
        write_text_atomic(blocker / "out.txt", "data")  # its folder is a file
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(OutputError, match="^" + re.escape(f"{folder}: cannot replace it")) as info:
        write_bytes_atomic(folder, b"data")  # a folder is in the way
    assert isinstance(info.value, DemoskillError) and isinstance(info.value, OSError)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "folder"]  # no temporaries
    assert list(folder.iterdir()) == []
