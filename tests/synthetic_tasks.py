"""A synthetic pick-and-place task with known segments and frames, shared by the tests.

Reach above object A, return home, reach above object B, return home, in random scenes:
minimum-jerk segments between 8-D waypoints (x y z qx qy qz qw gripper) at 10 Hz.
"""

from __future__ import annotations

import itertools

import numpy as np
from scipy.spatial.transform import Rotation

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, Scene
from demoskill.frames import DemoFrames, FrameAssignment, SegmentFrame
from demoskill.segment.result import Segmentation

HOME = np.array([0.3, 0.0, 0.35])
ABOVE = np.array([0.0, 0.0, 0.05])
TASK_FRAMES = ("A", "robot", "B", "robot")
RATE = 10.0


# -- the synthetic task ------------------------------------------------------------------------
def min_jerk_profile(n: int) -> np.ndarray:
    """s(u) = 10u³ − 15u⁴ + 6u⁵ at u = 1/n, ..., 1 (just after the start, exactly the end)."""
    u = np.arange(1, n + 1) / n
    return 10 * u**3 - 15 * u**4 + 6 * u**5


def pose(position: np.ndarray, yaw: float, gripper: float) -> np.ndarray:
    """An 8-D state: position, gripper pointing down turned by ``yaw`` about z, gripper."""
    q = (Rotation.from_euler("z", yaw) * Rotation.from_euler("x", np.pi)).as_quat()
    return np.concatenate([position, q, [gripper]])


def cartesian_demo(
    waypoints: list[np.ndarray], scene: Scene, name: str, rng: np.random.Generator
) -> tuple[Demonstration, np.ndarray]:
    """Minimum-jerk segments between 8-D waypoints (orientation by slerp), 10 Hz."""
    rows, labels = [waypoints[0][None, :]], [0]
    for k, (a, b) in enumerate(itertools.pairwise(waypoints)):
        s = min_jerk_profile(int(rng.integers(18, 30)))
        segment = a + s[:, None] * (b - a)
        rotations = Rotation.from_quat([a[3:7], b[3:7]])
        relative = (rotations[0].inv() * rotations[1]).as_rotvec()
        q = (rotations[0] * Rotation.from_rotvec(s[:, None] * relative)).as_quat()
        segment[:, 3:7] = q
        rows.append(segment)
        labels += [k % 2] * len(s)  # reach = skill 0, return home = skill 1
    values = np.concatenate(rows)
    times = np.arange(len(values)) / RATE
    return Demonstration(times, values, CARTESIAN_CHANNELS, scene=scene, name=name), np.array(
        labels
    )


def random_scene(rng: np.random.Generator, yaw: bool = False) -> Scene:
    """A and B on the table, at least 15 cm apart (with a random yaw if ``yaw``)."""
    while True:
        xy = rng.uniform([0.45, -0.3], [0.75, 0.3], size=(2, 2))
        if np.linalg.norm(xy[0] - xy[1]) > 0.15:
            break
    objects = {}
    for name, p in zip("AB", xy, strict=True):
        entry: dict = {"position": np.append(p, 0.02)}
        if yaw:
            entry["orientation"] = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi)).as_quat()
        objects[name] = entry
    return Scene(objects)


def reach_offset(scene: Scene, name: str, full_pose: bool) -> tuple[np.ndarray, float]:
    """Where the task reaches for object ``name``: 5 cm above it, or (full pose) 5 cm above and
    4 cm along its own x axis with the gripper turned with it."""
    p = scene.position(name)
    if not full_pose:
        return p + ABOVE, 0.3
    rotation = Rotation.from_quat(scene[name].orientation)
    return p + rotation.apply([0.04, 0.0, 0.05]), rotation.as_euler("xyz")[2] + 0.3


def pick_place_task(
    seed: int, n_demos: int = 5, full_pose: bool = False, noise: float = 0.001
) -> tuple[list[Demonstration], Segmentation]:
    """The four-segment task: reach A, home, reach B, home, in ``n_demos`` random scenes."""
    rng = np.random.default_rng(seed)
    demos, labels = [], []
    for d in range(n_demos):
        scene = random_scene(rng, yaw=full_pose)
        jitter = rng.normal(0.0, noise, size=(4, 3))
        a, yaw_a = reach_offset(scene, "A", full_pose)
        b, yaw_b = reach_offset(scene, "B", full_pose)
        waypoints = [
            pose(HOME, 0.0, 0.0),
            pose(a + jitter[0], yaw_a, 0.0),
            pose(HOME + jitter[1], 0.0, 1.0),
            pose(b + jitter[2], yaw_b, 1.0),
            pose(HOME + jitter[3], 0.0, 0.0),
        ]
        demo, lab = cartesian_demo(waypoints, scene, f"demo{d}", rng)
        demos.append(demo)
        labels.append(lab)
    return demos, Segmentation.from_labels(labels, names=[d.name for d in demos])


def known_frames(
    segmentation: Segmentation, frames: tuple[str | None, ...] = TASK_FRAMES, **kw
) -> FrameAssignment:
    """The frames the construction implies, as a FrameAssignment."""
    demos = []
    for i, d in enumerate(segmentation.demos):
        segs = segmentation.segments(i)
        demos.append(
            DemoFrames(
                d.name,
                tuple(SegmentFrame(s.start, s.end, s.skill, f) for s, f in zip(segs, frames)),  # noqa: B905
            )
        )
    return FrameAssignment(tuple(demos), ("robot", "A", "B"), 0.04, **kw)
