"""One demonstration from several consecutive recordings (a bag split into parts).

Recordings are parts of one demonstration when their names differ only by a trailing part
number: ``run3_part1.bag run3_part2.bag``, ``demo_2024-05-02-10-11-12_0.bag`` (``rosbag record
--split``), ``part1 part2`` (named after their folder). Parts are put in time order (their
absolute start stamps when every part has one, as bags do; else their part numbers) and
concatenated; the time between parts is kept, and reported as ``metadata["join_gaps_s"]``.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from demoskill.demo import Demonstration
from demoskill.exceptions import DemoFormatError
from demoskill.io._common import build_demonstration

#: ``<stem><separator>[part|split|seg]<separator><number>`` at the end of a recording's name.
PART_NUMBER = re.compile(r"^(?P<stem>.*?)[_\-. ]*(?:part|split|seg)?[_\-. ]?(?P<number>\d+)$", re.I)


def recording_stem(path: Path) -> tuple[str, int | None]:
    """``(name without the part number, part number)`` of a recording's path.

    A name that is only a part number (``part2.bag``) takes its folder's name.
    """
    stem = path.name if path.is_dir() else path.stem
    match = PART_NUMBER.match(stem)
    if match is None:
        return stem, None
    return match["stem"] or path.resolve().parent.name or stem, int(match["number"])


def group_parts(paths: Sequence[Path]) -> list[list[int]]:
    """Indices of ``paths`` grouped into recordings (by :func:`recording_stem` and folder),
    groups in order of first appearance, parts ordered by part number."""
    groups: dict[tuple[str, str], list[tuple[int, int]]] = {}
    for i, path in enumerate(paths):
        stem, number = recording_stem(path)
        key = (str(path.resolve().parent), stem)
        groups.setdefault(key, []).append((number if number is not None else -1, i))
    return [[i for _, i in sorted(members)] for members in groups.values()]


def _origin_ns(demo: Demonstration) -> int | None:
    origin = demo.metadata.get("time_origin_ns")
    return None if origin is None else int(origin)


def join_demonstrations(demos: Sequence[Demonstration], name: str) -> Demonstration:
    """Concatenate consecutive parts of one recording into one demonstration.

    Parameters
    ----------
    demos : sequence of Demonstration
        The parts, with the same channels and the same joints (in any order: they are put in
        the first part's). When every part has an absolute
        start stamp (``metadata["time_origin_ns"]``, which the bag reader sets), they are put
        in time order and the real time between them is kept; otherwise they are taken in the
        order given, each one sampling period (the median step of the part before) after the
        previous one.
    name : str
        The joined demonstration's name.

    Returns
    -------
    Demonstration
        Times from 0; the scene of the first part, plus objects that only later parts saw;
        ``metadata`` of the first part plus ``parts`` (each part's source) and
        ``join_gaps_s`` (the time between consecutive parts, seconds).

    Raises
    ------
    DemoFormatError
        When the parts' channels or joints differ, or two parts overlap in time.
    """
    if len(demos) == 1:
        return demos[0]
    demos = [_joints_in_order(d, demos[0]) for d in demos]
    _check_same_layout(demos)
    origins = [_origin_ns(d) for d in demos]
    if all(o is not None for o in origins):
        order = sorted(range(len(demos)), key=lambda i: origins[i])  # type: ignore[arg-type,return-value]
        demos = [demos[i] for i in order]
        # differences of integer stamps: seconds since 1970 as floats lose 0.2 µs
        starts = [(origins[i] - origins[order[0]]) / 1e9 for i in order]  # type: ignore[operator]
    else:
        starts = [0.0]
        for previous in demos[:-1]:
            period = float(np.median(np.diff(previous.times))) if previous.n_steps > 1 else 0.1
            starts.append(starts[-1] + previous.duration + period)
    times, gaps = [], []
    for k, (demo, start) in enumerate(zip(demos, starts, strict=True)):
        part_times = demo.times - demo.times[0] + start
        if k:
            gap = float(part_times[0] - times[-1][-1])
            if gap <= 0:
                raise DemoFormatError(
                    f"{_source(demo)}: starts {-gap:.3f} s before {_source(demos[k - 1])} ends; "
                    "parts joined into one demonstration must follow each other in time"
                )
            gaps.append(gap)
        times.append(part_times)
    scene: dict[str, Any] = {}
    for demo in demos:
        for key, pose in demo.scene.objects.items():
            scene.setdefault(key, pose)
    first = demos[0]
    metadata = {
        **dict(first.metadata),
        "parts": [_source(d) for d in demos],
        "join_gaps_s": gaps,
    }
    joints = None if first.joints is None else np.vstack([d.joints for d in demos])
    return build_demonstration(
        _source(first),
        times=np.concatenate(times),
        values=np.vstack([d.values for d in demos]),
        channels=first.channels,
        joints=joints,
        joint_names=first.joint_names,
        scene=scene,
        name=name,
        metadata=metadata,
    )


def _source(demo: Demonstration) -> str:
    return str(demo.metadata.get("source", demo.name))


def _joints_in_order(demo: Demonstration, first: Demonstration) -> Demonstration:
    """``demo`` with its joint columns in the order of ``first``'s, when both have the same
    joints (a recorder may list them in another order in each part)."""
    names, wanted = demo.joint_names, first.joint_names
    if names is None or wanted is None or names == wanted or sorted(names) != sorted(wanted):
        return demo
    order = [names.index(n) for n in wanted]
    return demo.replace(joints=np.asarray(demo.joints)[:, order], joint_names=wanted)


def _check_same_layout(demos: Sequence[Demonstration]) -> None:
    first = demos[0]
    for demo in demos[1:]:
        if demo.channels != first.channels:
            raise DemoFormatError(
                f"{_source(demo)}: channels {' '.join(demo.channels)} differ from those of "
                f"{_source(first)} ({' '.join(first.channels)}); parts joined into one "
                "demonstration need the same channels"
            )
        if demo.joint_names != first.joint_names:
            raise DemoFormatError(
                f"{_source(demo)}: joints {' '.join(demo.joint_names or ['none'])} differ from "
                f"those of {_source(first)} ({' '.join(first.joint_names or ['none'])})"
            )


def unique_names(demos: Sequence[Demonstration], paths: Sequence[Path]) -> list[Demonstration]:
    """``demos`` with names made unique by their paths: a name two demonstrations share is
    prefixed by as many parent folders as it takes (``a/run1``, ``b/run1``), else numbered."""
    names = [d.name for d in demos]
    for level in range(1, 8):
        clashes = {n for n in names if names.count(n) > 1}
        if not clashes:
            break
        for i, (demo, path) in enumerate(zip(demos, paths, strict=True)):
            if names[i] in clashes:
                parents = path.resolve().parts[-1 - level : -1]
                names[i] = "/".join([*parents, demo.name]) if parents else names[i]
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        count = seen.get(name, 0)
        seen[name] = count + 1
        if count:
            names[i] = f"{name}#{count + 1}"
    return [d if d.name == n else d.replace(name=n) for d, n in zip(demos, names, strict=True)]
