"""``demoskill segment`` end to end on small synthetic input."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from demoskill.cli import main
from demoskill.segment.synthetic import sample_bparhmm


def _write_demos(folder, seed=3):
    arrays, labels, _ = sample_bparhmm(3, [60, 50, 70], 2, 2, order=1, seed=seed)
    folder.mkdir()
    for i, a in enumerate(arrays):
        np.savetxt(folder / f"demo{i}.dat", a, fmt="%.6f")
    return arrays, labels


def test_segment_writes_design_json_and_plot(tmp_path, capsys):
    arrays, _ = _write_demos(tmp_path / "demos")
    out = tmp_path / "seg.json"
    plot = tmp_path / "seg.png"
    status = main(
        ["segment", str(tmp_path / "demos"), "--chains", "2", "--iters", "5", "--seed", "7",
         "--out", str(out), "--plot", str(plot)]
    )  # fmt: skip
    assert status == 0
    data = json.loads(out.read_text())
    assert {"demos", "skills", "chains", "best_chain", "settings"} <= set(data)
    assert [d["name"] for d in data["demos"]] == ["demo0", "demo1", "demo2"]
    for demo, array in zip(data["demos"], arrays, strict=True):
        assert len(demo["labels"]) == array.shape[0]  # one label per input row
        segs = demo["segments"]
        assert segs[0]["start"] == 0 and segs[-1]["end"] == array.shape[0]
        assert all(a["end"] == b["start"] for a, b in itertools.pairwise(segs))
        for s in segs:
            assert set(demo["labels"][s["start"] : s["end"]]) == {s["skill"]}
    used = sorted({k for d in data["demos"] for k in d["labels"]})
    assert data["skills"] == used
    assert len(data["chains"]) == 2
    assert 0 <= data["best_chain"] < 2
    best = data["chains"][data["best_chain"]]["log_posterior"]
    assert best == max(c["log_posterior"] for c in data["chains"])
    assert all(isinstance(c["seed"], int) for c in data["chains"])
    assert plot.stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert f"{len(used)} skills" in printed and "best chain" in printed


def test_equalize_speed_labels_every_input_row(tmp_path):
    """A demo shown at half speed (every row twice as dense) is stretched back and labelled."""
    arrays, _ = _write_demos(tmp_path / "demos")
    slow = np.repeat(arrays[0], 2, axis=0)
    np.savetxt(tmp_path / "demos" / "demo3.dat", slow, fmt="%.6f")
    out = tmp_path / "seg.json"
    args = ["segment", str(tmp_path / "demos"), "--chains", "1", "--iters", "5", "--seed", "2"]
    # as recorded: smoothing would change the noise demos' path speeds, not the slow one's
    args += ["--preprocess", "none"]
    assert main([*args, "--equalize-speed", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["settings"]["equalize_speed"] is True
    factors = data["settings"]["speed_warp"]["factors"]
    assert factors[3] < 0.75 * min(factors[:3])  # the slow demo is compressed the most
    assert [len(d["labels"]) for d in data["demos"]] == [60, 50, 70, 120]


def test_same_seed_same_json(tmp_path):
    _write_demos(tmp_path / "demos")
    outs = []
    for name in ("a.json", "b.json"):
        out = tmp_path / name
        args = ["segment", str(tmp_path / "demos"), "--chains", "2", "--iters", "3"]
        assert main([*args, "--seed", "11", "--quiet", "--out", str(out)]) == 0
        outs.append(json.loads(out.read_text()))
    assert outs[0]["demos"] == outs[1]["demos"]
    assert outs[0]["chains"] == outs[1]["chains"]


def test_bad_input_exits_2_with_one_line(tmp_path, capsys):
    folder = tmp_path / "demos"
    _write_demos(folder)
    bad = folder / "demo1.dat"
    lines = bad.read_text().splitlines()
    lines[4] = "0.1 oops"
    bad.write_text("\n".join(lines) + "\n")
    out = tmp_path / "seg.json"
    out.write_text("keep me")
    status = main(["segment", str(folder), "--iters", "2", "--out", str(out), "--quiet"])
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert "demo1.dat" in err
    assert out.read_text() == "keep me"  # nothing already saved is touched


def test_missing_input_exits_2(tmp_path, capsys):
    status = main(["segment", str(tmp_path / "nothing_here"), "--quiet"])
    assert status == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_rejects_non_positive_counts(tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["segment", str(tmp_path), "--chains", "0"])
    assert exc.value.code == 2


def test_preprocess_paper_keeps_one_label_per_input_row(tmp_path):
    arrays, _, _ = sample_bparhmm(2, [120, 100], 2, 2, order=1, seed=4)
    folder = tmp_path / "demos"
    folder.mkdir()
    for i, a in enumerate(arrays):  # recorded at 20 Hz; the paper's preprocessing resamples
        t = np.arange(a.shape[0]) / 20.0
        rows = "\n".join(f"{ti:.4f},{x:.6f},{y:.6f}" for ti, (x, y) in zip(t, a, strict=True))
        (folder / f"d{i}.csv").write_text("t,x,y\n" + rows + "\n")
    out = tmp_path / "seg.json"
    args = ["segment", str(folder), "--chains", "1", "--iters", "3", "--seed", "1"]
    assert main([*args, "--preprocess", "paper", "--quiet", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert [len(d["labels"]) for d in data["demos"]] == [120, 100]


def test_summary_of_a_file_written_before_log_posteriors_were_kept(tmp_path):
    from demoskill.cli.segment import summary
    from demoskill.segment.result import Segmentation

    _write_demos(tmp_path / "demos")
    out = tmp_path / "seg.json"
    assert main(["segment", str(tmp_path / "demos"), "--chains", "2", "--iters", "2",
                 "--seed", "1", "--quiet", "--out", str(out)]) == 0  # fmt: skip
    data = json.loads(out.read_text())
    for chain in data["chains"]:
        del chain["log_posterior"]
    out.write_text(json.dumps(data))
    text = summary(Segmentation.load(out))
    assert "log likelihood" in text and "log posterior" not in text


def test_scheduler_gives_the_local_json(tmp_path, dask_client):
    """``--scheduler ADDRESS``: the chains run on the cluster, the output is the local run's."""
    _write_demos(tmp_path / "demos")
    args = ["segment", str(tmp_path / "demos"), "--chains", "3", "--iters", "4", "--seed", "5"]
    address = dask_client.scheduler.address
    assert main([*args, "--quiet", "--out", str(tmp_path / "local.json")]) == 0
    assert (
        main([*args, "--quiet", "--out", str(tmp_path / "dask.json"), "--scheduler", address]) == 0
    )
    local, remote = (json.loads((tmp_path / n).read_text()) for n in ("local.json", "dask.json"))
    assert local["demos"] == remote["demos"] and local["chains"] == remote["chains"]


def test_an_unreachable_scheduler_exits_2_with_one_line(tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    from demoskill import _parallel

    monkeypatch.setattr(_parallel, "CONNECT_TIMEOUT_S", 0.5)
    _write_demos(tmp_path / "demos")
    args = ["segment", str(tmp_path / "demos"), "--iters", "2", "--quiet"]
    assert main([*args, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("demoskill segment: error: no dask scheduler reachable at")
