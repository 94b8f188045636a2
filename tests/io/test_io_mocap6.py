"""The shared mocap6 recordings read as the paper's benchmark expects."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.io import demonstration_files, load_demonstration, load_demonstrations

ROWS = {"13_29": 383, "13_30": 206, "13_31": 252, "14_06": 447, "14_14": 388, "14_20": 388}


def test_mocap6_folder_gives_six_demonstrations(mocap6_dir):
    demos = load_demonstrations(mocap6_dir / "demos")
    assert [d.name for d in demos] == list(ROWS)
    assert [d.n_steps for d in demos] == list(ROWS.values())
    assert all(d.n_dims == 12 for d in demos)
    assert sum(d.n_steps for d in demos) == 2064
    for demo in demos:
        assert demo.metadata["rate"] == 10.0
        assert demo.rate == pytest.approx(10.0)
        assert demo.duration == pytest.approx((demo.n_steps - 1) / 10)
    # first value of 13_29 as printed in the file
    assert demos[0].values[0, 0] == -1.699916 and demos[0].values[0, 11] == -17.551537


def test_mocap6_root_skips_readme_licences_and_labels(mocap6_dir):
    # the root holds only README.md, LICENSE-* and the demos/ and labels/ folders
    assert demonstration_files(mocap6_dir) == []
    files = demonstration_files(mocap6_dir / "demos")
    assert [f.name for f in files] == [f"{name}.dat" for name in ROWS]


def test_mocap6_channels_and_rate_options(mocap6_dir):
    names = [f"joint{i}" for i in range(12)]
    demo = load_demonstration(mocap6_dir / "demos" / "13_30.dat", channels=names, rate=120.0)
    assert demo.channels == tuple(names)
    np.testing.assert_allclose(demo.times[-1], 205 / 120)
