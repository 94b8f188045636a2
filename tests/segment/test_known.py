"""Segmenting a new demonstration with the skills of a library (known features)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoskillError, SegmentationError
from demoskill.library import SkillLibrary
from demoskill.preprocess import DifferenceNormalizer
from demoskill.segment.estimator import BPARHMM
from demoskill.segment.known import KnownSkills, labels_and_known
from demoskill.segment.result import Segmentation
from demoskill.segment.synthetic import sample_bparhmm, sample_data_given_state

CHANNELS = ("a", "b")
#: demos 0-2 build the library from skills 0-3; demo 3 uses 0 and 2 and the new skill 4
OWNERSHIP = np.array(
    [[1, 1, 1, 0, 0], [1, 0, 1, 1, 0], [0, 1, 1, 1, 0], [1, 0, 1, 0, 1]], dtype=bool
)


def _demos(arrays):
    return [
        Demonstration(0.1 * np.arange(len(a)), a, CHANNELS, name=f"d{i}")
        for i, a in enumerate(arrays)
    ]


@pytest.fixture(scope="module")
def synthetic_library():
    arrays, labels, params = sample_bparhmm(4, 300, 2, 5, ownership=OWNERSHIP, seed=3)
    demos = _demos(arrays)
    library = SkillLibrary(CHANNELS, 1, DifferenceNormalizer().fit(demos[:3]))
    mapping = library.add_task(
        "synthetic", demos[:3], Segmentation.from_labels(labels[:3], names=["d0", "d1", "d2"])
    )
    assert mapping == {0: 0, 1: 1, 2: 2, 3: 3}
    return library, demos[3], labels[3], params


def _segment(demos, library, chains, iters, seed, **settings):
    model = BPARHMM(
        n_chains=chains,
        n_iter=iters,
        random_state=seed,
        n_jobs=1,
        known_skills=library.known_skills(),
        **settings,
    )
    return model.fit_predict(demos)


def _majority(labels: np.ndarray, true: np.ndarray, skill: int) -> int:
    values, counts = np.unique(labels[true == skill], return_counts=True)
    return int(values[np.argmax(counts)])


def test_known_segments_get_library_ids_and_new_motion_a_new_skill(synthetic_library):
    library, new_demo, true, _ = synthetic_library
    seg = _segment([new_demo], library, 2, 60, 0)
    known = {int(k): v for k, v in seg.settings["known_skills"].items()}
    labels = seg.demos[0].labels
    assert known[_majority(labels, true, 0)] == 0
    assert known[_majority(labels, true, 2)] == 2
    assert _majority(labels, true, 4) not in known  # the new skill is not a library skill
    # most of every true segment carries its majority label
    for skill in (0, 2, 4):
        assert np.mean(labels[true == skill] == _majority(labels, true, skill)) > 0.8
    assert seg.settings["known"]["ids"] == [0, 1, 2, 3]


def test_same_seed_same_result(synthetic_library):
    library, new_demo, _, _ = synthetic_library
    a = _segment([new_demo], library, 1, 5, 4)
    b = _segment([new_demo], library, 1, 5, 4)
    assert np.array_equal(a.demos[0].labels, b.demos[0].labels)
    assert a.settings["known_skills"] == b.settings["known_skills"]


def test_a_noisier_new_demo_gets_its_noise_scale_from_the_library(synthetic_library):
    """With a library the scale of a new demo is anchored by the library's data (at scale 1):
    the same new demo drawn from the same skills and innovations, once with their noise and
    once with 4 times its variance, gets scales about 4 apart (each is pulled below its truth
    by the broad prior of Sigma, the same for both). Alone, without a library, a demo's scale
    is fixed at 1."""
    library, new_demo, true, params = synthetic_library
    scales = []
    for variance in (1.0, 4.0):
        state = SimpleNamespace(
            A=params.A, Sigma=params.Sigma, modes=[true[1:]], noise_scales=[variance]
        )
        values = sample_data_given_state(state, [true.size], 7, initial=[new_demo.values[:1]])
        model = BPARHMM(n_chains=1, n_iter=60, random_state=0, n_jobs=1, noise_scales=True,
                        known_skills=library.known_skills())  # fmt: skip
        scales.append(float(model.fit([new_demo.replace(values=values[0])]).noise_scales_[0]))
    assert 2.5 < scales[1] / scales[0] < 6.0
    alone = BPARHMM(n_chains=1, n_iter=5, random_state=0, noise_scales=True).fit([new_demo])
    assert alone.noise_scales_.tolist() == [1.0]


def test_known_skills_prior_counts(synthetic_library):
    library, _, _, _ = synthetic_library
    known = library.known_skills()
    # m_k: the library demonstrations whose true labels use skill k (OWNERSHIP rows 0-2)
    assert known.demo_counts.tolist() == OWNERSHIP[:3, :4].sum(axis=0).tolist()
    assert known.n_library_demos == 3
    assert known.n.sum() == 3 * 299  # every AR step of the three library demos


def test_channels_order_and_inputs_are_checked(synthetic_library):
    library, new_demo, _, _ = synthetic_library
    swapped = new_demo.replace(values=new_demo.values[:, ::-1], channels=("b", "a"))
    with pytest.raises(SegmentationError, match=r"channels \(b a\); the library has \(a b\)"):
        _segment([swapped], library, 1, 1, 0)
    with pytest.raises(SegmentationError, match="Demonstration objects"):
        _segment([new_demo.values], library, 1, 1, 0)
    with pytest.raises(SegmentationError, match="VAR\\(1\\); the segmenter has AR order 2"):
        _segment([new_demo], library, 1, 1, 0, order=2)
    with pytest.raises(DemoskillError, match="KnownSkills"):
        BPARHMM(n_chains=1, n_iter=1, known_skills=library).fit([new_demo])


def test_known_skills_rejects_bad_counts():
    z = np.zeros((1, 2, 2))
    with pytest.raises(SegmentationError, match=r"1\.\.n_library_demos"):
        KnownSkills(np.array([0]), z, z, z, np.ones(1), np.array([2]), 1)


def test_labels_and_known_maps_compact_labels_to_ids():
    modes = [np.array([3, 3, 0, 0, 2])]
    labels, known = labels_and_known(modes, [6], np.array([10, 11, 12]))
    assert labels[0].tolist() == [0, 0, 0, 1, 1, 2]
    assert known == {1: 10, 2: 12}  # mode 3 is a new skill
