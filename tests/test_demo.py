"""The data model's validation: Demonstration, Scene, ObjectPose."""

from __future__ import annotations

import numpy as np
import pytest

from demoskill.demo import (
    CARTESIAN_CHANNELS,
    Demonstration,
    ObjectPose,
    Scene,
    check_same_channels,
)
from demoskill.exceptions import InvalidDemonstrationError


def _demo(**changes) -> Demonstration:
    fields = {
        "times": np.arange(4) / 10,
        "values": np.arange(8.0).reshape(4, 2),
        "channels": ("a", "b"),
        "name": "d",
    }
    fields.update(changes)
    return Demonstration(**fields)


def test_valid_demonstration_properties():
    demo = _demo()
    assert (demo.n_steps, demo.n_dims) == (4, 2)
    assert demo.duration == pytest.approx(0.3) and demo.rate == pytest.approx(10.0)
    assert demo.channel("b").tolist() == [1.0, 3.0, 5.0, 7.0]
    assert demo.select(["b", "a"])[0].tolist() == [1.0, 0.0]
    assert _demo(channels=()).channels == ("c0", "c1")


@pytest.mark.parametrize(
    ("changes", "pattern"),
    [
        ({"values": [[0.0, 1.0], [np.nan, 0.0], [0, 0], [0, 0]]}, "values at row 1 are not finite"),
        ({"values": np.full((4, 2), np.inf)}, "values at row 0 are not finite"),
        ({"times": [0.0, np.inf, 2, 3]}, "time at row 1 is not finite"),
        ({"times": [0.0, 0.2, 0.2, 0.3]}, "times must strictly increase; row 2"),
        ({"times": [0.0, 0.2, 0.1, 0.3]}, "times must strictly increase; row 2"),
        ({"times": [0.0, 0.1]}, "2 time stamps for 4 rows"),
        ({"values": np.zeros(4)}, r"values must have 2 dimension\(s\)"),
        ({"values": np.zeros((0, 2)), "times": []}, "is empty"),
        ({"channels": ("a",)}, "2 value columns but 1 channel names"),
        ({"channels": ("a", "a")}, "channel names must be unique"),
        ({"values": [["x", "y"]] * 4}, "values is not numeric"),
        ({"joints": np.zeros((3, 2))}, "3 joint rows for 4 rows"),
        ({"joints": np.full((4, 1), np.nan)}, "joints at row 0 are not finite"),
        ({"joints": np.zeros((4, 2)), "joint_names": ("q",)}, "2 joint columns but 1 joint names"),
        ({"joint_names": ("q",)}, "joint_names given without joints"),
    ],
)
def test_invalid_demonstrations_are_named(changes, pattern):
    with pytest.raises(InvalidDemonstrationError, match=pattern) as info:
        _demo(**changes)
    assert "'d'" in str(info.value)


def test_demonstration_is_immutable_and_copies_its_input():
    values = np.zeros((4, 2))
    demo = _demo(values=values)
    values[0, 0] = 5.0
    assert demo.values[0, 0] == 0.0
    with pytest.raises(ValueError, match="read-only"):
        demo.values[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        demo.times[0] = 1.0
    with pytest.raises(AttributeError):
        demo.name = "other"
    with pytest.raises(TypeError):
        demo.metadata["k"] = 1
    changed = demo.replace(name="e")
    assert changed.name == "e" and demo.name == "d"


def test_missing_channel_names_the_channels_present():
    with pytest.raises(InvalidDemonstrationError, match=r"no channel 'z' \(channels: a b\)"):
        _demo().channel("z")


def test_scene_validation_and_quaternion_norm():
    scene = Scene(
        {"block": [0.1, 0.2, 0.3], "cup": {"position": [0, 0, 1], "orientation": [0, 0, 0, 1.0005]}}
    )
    assert scene.names == ("block", "cup")
    np.testing.assert_allclose(np.linalg.norm(scene["cup"].orientation), 1.0)  # renormalised
    assert Scene.from_dict(scene.to_dict()) == scene
    with pytest.raises(
        InvalidDemonstrationError,
        match=r"scene object 'cup': object orientation is not a unit quaternion: norm 2",
    ):
        Scene({"cup": {"position": [0, 0, 1], "orientation": [0, 0, 0, 2.0]}})
    with pytest.raises(InvalidDemonstrationError, match="3 finite numbers"):
        ObjectPose([0.0, np.nan, 1.0])
    with pytest.raises(InvalidDemonstrationError, match="needs a 'position'"):
        Scene({"cup": {"orientation": [0, 0, 0, 1]}})
    with pytest.raises(KeyError, match=r"no object 'bin' \(objects: block, cup\)"):
        scene.position("bin")
    with pytest.raises(ValueError, match="read-only"):
        scene["block"].position[0] = 1.0


def test_check_same_channels():
    a = _demo()
    assert check_same_channels([a, a]) == ("a", "b")
    other = Demonstration(np.arange(2.0), np.zeros((2, 8)), CARTESIAN_CHANNELS, name="c")
    with pytest.raises(
        InvalidDemonstrationError, match=r"demos\[1\] \('c'\) has 8 channels; expected 2"
    ):
        check_same_channels([a, other])


def test_demonstrations_and_scenes_pickle_exactly_and_stay_frozen():
    import pickle

    import numpy as np

    from demoskill.demo import Demonstration, Scene

    scene = Scene({"a": {"position": [0.1, 0.2, 0.3], "orientation": [0, 0, 0, 1]}, "b": [1, 2, 3]})
    demo = Demonstration(
        np.arange(3.0),
        np.ones((3, 2)),
        ("u", "v"),
        np.zeros((3, 1)),
        ("j",),
        scene,
        "d",
        {"k": [1, 2]},
    )
    back = pickle.loads(pickle.dumps(demo))
    assert back.name == "d" and back.channels == ("u", "v") and back.joint_names == ("j",)
    np.testing.assert_array_equal(back.values, demo.values)
    np.testing.assert_array_equal(back.joints, demo.joints)
    assert back.scene == scene and dict(back.metadata) == {"k": [1, 2]}
    assert not back.values.flags.writeable
    assert pickle.loads(pickle.dumps(scene)) == scene
