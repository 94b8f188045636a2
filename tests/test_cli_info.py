"""``demoskill info``: the table, the reading options and the one-line errors."""

from __future__ import annotations

import json

import numpy as np

from demoskill.cli import main
from demoskill.demo import Demonstration
from demoskill.io import save_demonstration


def test_info_table_for_mocap6(mocap6_dir, capsys):
    assert main(["info", str(mocap6_dir / "demos")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "steps", "duration_s", "rate_hz", "channels", "objects"]
    rows = [line.split() for line in lines[1:7]]
    assert [r[0] for r in rows] == ["13_29", "13_30", "13_31", "14_06", "14_14", "14_20"]
    assert [int(r[1]) for r in rows] == [383, 206, 252, 447, 388, 388]
    assert rows[0][2:5] == ["38.200", "10", "12:"]
    assert lines[-1] == "6 demonstration(s), 2064 steps"


def test_info_options_and_objects(tmp_path, capsys):
    (tmp_path / "a.txt").write_text("1 2\n3 4\n5 6\n")
    demo = Demonstration(
        np.arange(3) / 2, np.zeros((3, 1)), ("g",), scene={"block": [0, 0, 0]}, name="b"
    )
    save_demonstration(demo, tmp_path / "b.npz")
    code = main(
        [
            "info",
            str(tmp_path / "a.txt"),
            str(tmp_path / "b.npz"),
            "--rate",
            "4",
            "--channels",
            "p,q",
        ]
    )
    assert code == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[1:3]]
    assert rows[0] == ["a", "3", "0.500", "4", "2:", "p", "q", "-"]
    assert rows[1] == ["b", "3", "1.000", "2", "1:", "g", "block"]


def test_info_unreadable_input_is_one_line_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,x\n0,1\n0.5,nan\n")
    assert main(["info", str(bad)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    (line,) = captured.err.splitlines()
    assert (
        line
        == f"demoskill info: error: {bad}: line 3, column 2: value 'nan' is not finite (NaN or inf)"
    )
    mapping = tmp_path / "m.json"
    mapping.write_text(json.dumps({"channels": []}))
    save_demonstration(Demonstration(np.arange(2.0), np.zeros((2, 1))), tmp_path / "r.bag")
    assert main(["info", str(tmp_path / "r.bag"), "--mapping", str(mapping)]) == 2
    assert "non-empty list of channel groups" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "missing")]) == 2
    assert "no such file or folder" in capsys.readouterr().err
    # a mapping file is read even when no input is a bag, so a wrong one is never ignored
    good = tmp_path / "ok.csv"
    good.write_text("t,x\n0,1\n0.5,2\n")
    assert main(["info", str(good), "--mapping", str(tmp_path / "no.json")]) == 2
    assert f"{tmp_path / 'no.json'}: cannot read mapping file" in capsys.readouterr().err


def test_info_topic_options_build_a_mapping(tmp_path, capsys):
    # a bag in demoskill's own layout, read through a mapping given on the command line:
    # /demoskill/values carries Float64MultiArray rows [t, u, v]
    demo = Demonstration(np.arange(5) / 5, np.arange(10.0).reshape(5, 2), ("u", "v"), name="r")
    save_demonstration(demo, tmp_path / "r.bag")
    args = ["info", str(tmp_path / "r.bag"), "--topic", "/demoskill/values:data=t,u,v"]
    assert main(args) == 0
    row = capsys.readouterr().out.splitlines()[1].split()
    assert row == ["r", "5", "0.800", "5", "3:", "t", "u", "v", "-"]
    assert main([*args, "--mapping", "m.yaml"]) == 2
    assert "either --mapping or --topic" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "r.bag"), "--topic", "/demoskill/values:data=a"]) == 2
    assert "has 3 values but the mapping names 1: a" in capsys.readouterr().err
