"""``demoskill learn``: learn a task from demonstrations into a skill library on disk.

    demoskill learn INPUT... --library DIR [input options of demoskill info] [--task NAME]
                    [--robot ARM.urdf|ARM.xml --ee LINK [--base LINK] [--fixed-joint N=V]]
                    [--chains 10] [--iters 1000] [--jobs N] [--seed 0]
                    [--scheduler tcp://HOST:8786]
                    [--preprocess auto|paper|none] [--equalize-speed [auto|on|off]] [--quiet]

Runs :func:`demoskill.learn` on the demonstrations with the library's skills as known features
(when ``DIR`` holds a library) and adds the task to the library
(``SkillLibrary.open(DIR).add(task)``, a new library when ``DIR`` holds none yet). The addition
is made under the library's lock on top of whatever other writers saved meanwhile, so several
``learn`` runs into one library all land. Prints what was decided, which skills were recognised
and which are new. With ``--robot``, joint recordings become end-effector poses through the
robot's model first (``learn(..., robot=RobotModel(...))``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from demoskill.cli._common import add_sampler_arguments, equalize_speed_of, progress_of
from demoskill.cli.info import add_input_arguments, load_inputs, robot_from_args
from demoskill.exceptions import DemoskillError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "learn",
        help="learn a task into a skill library (segment, frames, DMPs)",
        description="Learn a task from demonstrations (segmentation with the library's skills, "
        "frames, DMPs) and add it to a skill library (created if new).",
    )
    add_input_arguments(parser)
    parser.add_argument("--library", required=True, metavar="DIR", help="the library folder")
    parser.add_argument("--task", default=None, help="task name (default task<n>)")
    add_sampler_arguments(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.library import SkillLibrary
    from demoskill.task import learn

    robot = robot_from_args(args)
    demos = load_inputs(args)
    if not demos:
        raise DemoskillError(f"no demonstrations found in {' '.join(args.inputs)}")
    library = SkillLibrary.open(args.library)
    before = len(library)
    task = learn(
        demos,
        chains=args.chains,
        iters=args.iters,
        seed=args.seed,
        jobs=args.jobs,
        progress=progress_of(args),
        library=library,
        name=args.task,
        preprocess=args.preprocess,
        equalize_speed=equalize_speed_of(args),
        robot=robot,
        client=args.scheduler,
    )
    stored = library.add(task)
    if not args.quiet:
        print(summary(task, stored, before, len(library), Path(args.library)), file=sys.stdout)
    return 0


def summary(task: Any, stored: Any, before: int, after: int, root: Path) -> str:
    """Task, decisions, recognised and new skills per demonstration, library size."""
    recognised = sorted(set(task.recognised.values()))
    new = sorted(set(stored.skill_map.values()) - set(recognised))
    lines = [
        f"task {stored.name!r}: {len(stored.demos)} demonstrations, "
        f"{stored.segmentation.n_skills} skills"
    ]
    lines += [f"  {key}: {text}" for key, text in task.decisions.items()]
    lines += [
        f"  recognised library skills: {' '.join(map(str, recognised)) or '-'}",
        f"  new skills: {' '.join(map(str, new)) or '-'}",
    ]
    for i, demo in enumerate(stored.segmentation.demos):
        ids = " ".join(str(s.skill) for s in stored.segmentation.segments(i))
        lines.append(f"  {demo.name}: library skills {ids}")
    lines.append(f"library {root}: {before} -> {after} skills")
    return "\n".join(lines)
