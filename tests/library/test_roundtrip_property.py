"""Round trip of random libraries (hypothesis): save then load gives the same library."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from demoskill.demo import Demonstration
from demoskill.library import SkillLibrary
from demoskill.segment.result import Segmentation

from .builders import libraries_equal

labels_strategy = st.lists(st.integers(0, 3), min_size=1, max_size=6)


@st.composite
def libraries(draw: st.DrawFn) -> SkillLibrary:
    n_dims = draw(st.integers(1, 3))
    order = draw(st.integers(1, 2))
    library = SkillLibrary([f"c{j}" for j in range(n_dims)], order=order)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    for t in range(draw(st.integers(0, 3))):
        demos, labels = [], []
        for i in range(draw(st.integers(1, 2))):
            runs = draw(labels_strategy)
            lab = np.repeat(runs, draw(st.integers(1, 5)))
            values = rng.standard_normal((lab.size, n_dims)) * 10.0 ** rng.integers(-8, 8)
            metadata = {"note": draw(st.text(max_size=5)), "k": draw(st.integers())}
            demos.append(
                Demonstration(
                    np.cumsum(rng.uniform(0.01, 1, lab.size)),
                    values,
                    library.channels,
                    name=f"d{i}",
                    metadata=metadata,
                )
            )
            labels.append(lab)
        seg = Segmentation.from_labels(labels, [d.name for d in demos])
        known = [k for k in seg.skills if draw(st.booleans())]
        skill_map = dict(zip(known, library.skill_ids, strict=False))
        library.add_task(f"task {t}", demos, seg, skill_map=skill_map)
    return library


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(libraries())
def test_save_load_round_trip(library: SkillLibrary) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        library.save(Path(tmp) / "lib")
        loaded = SkillLibrary.load(Path(tmp) / "lib")
        assert libraries_equal(library, loaded)
        assert [s.stats.n for s in loaded.skills] == [s.stats.n for s in library.skills]
