"""Segmentation results: segments from labels, JSON round trip, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from demoskill.exceptions import SegmentationError
from demoskill.segment import ChainSummary, Segment, Segmentation, segments_from_labels


def test_segments_are_maximal_runs_with_exclusive_ends():
    segs = segments_from_labels([3, 3, 3, 1, 1, 3, 0])
    assert segs == (Segment(0, 3, 3), Segment(3, 5, 1), Segment(5, 6, 3), Segment(6, 7, 0))
    # Segments tile the sequence exactly.
    assert sum(s.end - s.start for s in segs) == 7


def test_json_round_trip_is_exact(tmp_path):
    seg = Segmentation.from_labels(
        [np.array([0, 0, 1, 1, 2]), np.array([2, 2, 0])],
        names=["a", "b"],
        chains=(
            ChainSummary(7, -12.5, 3, np.array([-20.0, -12.5]), np.array([4, 3])),
            ChainSummary(8, -30.0, 2),
        ),
        best_chain=0,
        settings={"iters": 2, "gamma": np.float64(1.5)},
    )
    path = tmp_path / "seg.json"
    seg.save(path)
    data = json.loads(path.read_text())
    assert data["demos"][0]["segments"][1] == {"start": 2, "end": 4, "skill": 1}
    assert data["skills"] == [0, 1, 2]
    back = Segmentation.load(path)
    assert [d.name for d in back.demos] == ["a", "b"]
    for x, y in zip(back.labels, seg.labels, strict=True):
        np.testing.assert_array_equal(x, y)
    assert back.best_chain == 0 and back.chains[0].seed == 7
    np.testing.assert_array_equal(back.chains[0].log_likelihood_trace, [-20.0, -12.5])
    assert back.settings == {"iters": 2, "gamma": 1.5}


def test_corrupt_and_newer_files_raise_naming_the_file(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text('{"demos": [{"name": "a"}]}')
    with pytest.raises(SegmentationError, match=r"bad\.json"):
        Segmentation.load(bad)
    newer = tmp_path / "newer.json"
    newer.write_text('{"schema_version": 99, "demos": []}')
    with pytest.raises(SegmentationError, match="newer"):
        Segmentation.load(newer)
    truncated = tmp_path / "trunc.json"
    truncated.write_text('{"demos": [')
    with pytest.raises(SegmentationError, match=r"trunc\.json"):
        Segmentation.load(truncated)


def test_check_matches_names_the_demo():
    from demoskill.demo import Demonstration

    seg = Segmentation.from_labels([[0, 0, 1]], names=["d"])
    demo = Demonstration(np.arange(4.0), np.zeros((4, 2)), name="d")
    with pytest.raises(SegmentationError, match=r"demos\[0\].*4 rows.*3 labels"):
        seg.check_matches([demo])


def test_merge_short_segments_gives_one_row_runs_to_a_neighbour():
    from demoskill.segment.result import merge_short_segments

    seg = Segmentation.from_labels([[4, 0, 0, 1, 0, 0, 2], [3, 3, 5, 3]], names=["a", "b"])
    out = merge_short_segments(seg)
    np.testing.assert_array_equal(out.labels[0], [0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(out.labels[1], [3, 3, 3, 3])
    assert out.settings["merged_short_segments"] == 4
    assert all(s.end - s.start >= 2 for d in range(2) for s in out.segments(d))
