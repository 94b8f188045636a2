"""Markdown report pieces and stage timings shared by the experiments."""

from __future__ import annotations

import io
import time

import pytest

from demoskill.experiments.report import MarkdownReport, StageTimer, markdown_table


def test_markdown_table_formats_cells_and_escapes_pipes():
    text = markdown_table(["a", "b|c"], [[1.23456, True], [None, "x|y"]])
    assert text.splitlines() == [
        "| a | b\\|c |",
        "|---|---|",
        "| 1.23 | yes |",
        "| – | x\\|y |",
    ]


def test_markdown_table_rejects_ragged_rows():
    with pytest.raises(ValueError, match="row 1 has 1 cells for 2 columns"):
        markdown_table(["a", "b"], [[1, 2], [3]])


def test_stage_timer_accumulates_and_prints_stage_lines():
    stream = io.StringIO()
    timer = StageTimer(verbose=True, stream=stream)
    with timer.stage("work", "(twice)"):
        time.sleep(0.01)
    with timer.stage("work"):
        time.sleep(0.01)
    lines = stream.getvalue().splitlines()
    assert lines[0] == "[demoskill] work (twice) ..."
    assert lines[1].startswith("[demoskill] work done in ")
    assert len(lines) == 4
    assert timer.seconds["work"] >= 0.02
    assert timer.total >= timer.seconds["work"]
    rows = timer.rows()
    assert [r[0] for r in rows] == ["work", "total (wall)"]


def test_quiet_stage_timer_prints_nothing():
    stream = io.StringIO()
    timer = StageTimer(verbose=False, stream=stream)
    with timer.stage("work"):
        pass
    assert stream.getvalue() == ""
    assert set(timer.to_dict()) == {"work"}


def test_stage_timer_records_a_failing_stage():
    timer = StageTimer(verbose=False)
    with pytest.raises(RuntimeError), timer.stage("broken"):
        raise RuntimeError("boom")
    assert "broken" in timer.seconds


def test_report_links_figures_relative_to_its_folder(tmp_path):
    report = MarkdownReport("Title", tmp_path)
    report.heading("Section")
    report.paragraph("Some text.")
    report.bullets(["one", "two"])
    report.figure(tmp_path / "fig.png", "A caption")
    report.timings(StageTimer(verbose=False))
    path = report.write()
    text = path.read_text()
    assert path == tmp_path / "report.md"
    assert text.startswith("# Title\n\n## Section\n\nSome text.\n\n- one\n- two\n")
    assert "![A caption](fig.png)" in text
    assert str(tmp_path) not in text  # no absolute machine path in the report
    assert "## Timings" in text and "| total (wall) |" in text


def test_segmenter_row_names_the_settings_that_differ_from_the_defaults():
    from demoskill.experiments.report import segmenter_row
    from demoskill.segment.estimator import BPARHMM

    def row(name, model):
        used = None if model is None else model.model_settings()
        return segmenter_row({"settings": {"segmenter": name}, "segmenter_settings": used})

    assert row("default", BPARHMM(n_chains=2, equalize_speed="auto")) == [
        "segmenter", "default: the BPARHMM() defaults",
    ]  # fmt: skip
    framed = row("framed", BPARHMM.framed())[1]
    assert framed.startswith("framed: ") and framed.count("=") == 3
    for setting in ("frames='auto'", "prior_scale='residual'", "s0_factor=1.0"):
        assert setting in framed
    paper = row("paper", BPARHMM.paper())[1]
    for setting in ("s0_factor=0.75", "kappa_prior=[100.0, 1.0]", "select='likelihood'"):
        assert setting in paper
    assert "prior_scale" not in paper and "frames" not in paper  # the defaults' own
    assert row("default", None) == ["segmenter", "default (not used: the segmentation was given)"]
