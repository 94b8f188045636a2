"""Atomic writes leave the old file when the write fails."""

from __future__ import annotations

import pytest

from demoskill._atomic import atomic_path, write_text_atomic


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
