"""``demoskill learn``: learn a task from demonstrations into a skill library on disk.

    demoskill learn INPUT... --library DIR [--task NAME] [--chains 10] [--iters 1000]
                             [--jobs N] [--seed S] [--preprocess paper|none]
                             [--equalize-speed] [--quiet]

Loads the demonstrations, segments them with the BP-AR-HMM (with the library's skills as known
features when ``DIR`` holds a library), detects the segments' frames, fits a DMP per skill and
frame, adds the task to the library (a new library when ``DIR`` does not hold one yet) and saves
it atomically (:func:`demoskill.library.save_library`). Prints which skills were recognised and
which are new. See :mod:`demoskill.library.learning`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from demoskill.cli._common import add_sampler_arguments, show_progress
from demoskill.exceptions import DemoskillError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "learn",
        help="learn a task into a skill library (segment, frames, DMPs)",
        description="Segment demonstrations with the skills of a library, detect frames, fit "
        "DMPs and add the task to the library (created if new).",
    )
    parser.add_argument("inputs", nargs="+", metavar="INPUT", help="files or folders of demos")
    parser.add_argument("--library", required=True, metavar="DIR", help="the library folder")
    parser.add_argument("--task", default=None, help="task name (default task<n>)")
    add_sampler_arguments(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from demoskill.io import load_demonstrations
    from demoskill.library import SkillLibrary
    from demoskill.library.learning import learn_task

    demos = list(load_demonstrations(args.inputs))
    if not demos:
        raise DemoskillError(f"no demonstrations found in {' '.join(args.inputs)}")
    if args.preprocess == "paper":
        from demoskill.preprocess import preprocess_paper

        demos = preprocess_paper(demos)
    root = Path(args.library)
    library = SkillLibrary.load(root) if _holds_library(root) else None
    before = 0 if library is None else len(library)
    learned = learn_task(
        demos,
        library,
        task=args.task,
        chains=args.chains,
        iters=args.iters,
        seed=args.seed,
        jobs=args.jobs,
        equalize_speed=args.equalize_speed,
        progress=show_progress(args),
    )
    learned.library.save(root)
    if not args.quiet:
        print(summary(learned, before, root), file=sys.stdout)
    return 0


def _holds_library(root: Path) -> bool:
    """A library is there, or ``root`` is a non-empty folder (load then names the problem)."""
    from demoskill.library.store import MANIFEST

    if (root / MANIFEST).exists():
        return True
    return root.is_dir() and any(root.iterdir())


def summary(learned, before: int, root: Path) -> str:
    """Task, recognised and new skills, frames and DMPs, library size."""
    new = sorted(set(learned.skill_map.values()) - set(learned.recognised.values()))
    recognised = sorted(set(learned.recognised.values()))
    lines = [
        f"task {learned.task!r}: {len(learned.segmentation.demos)} demonstrations, "
        f"{learned.segmentation.n_skills} skills",
        f"  recognised library skills: {' '.join(map(str, recognised)) or '-'}",
        f"  new skills: {' '.join(map(str, new)) or '-'}",
    ]
    for i, demo in enumerate(learned.segmentation.demos):
        ids = " ".join(str(learned.skill_map[s.skill]) for s in learned.segmentation.segments(i))
        lines.append(f"  {demo.name}: library skills {ids}")
    lines.append(f"  DMPs fitted: {len(learned.dmps)} (skill, frame) pairs")
    lines.append(f"library {root}: {before} -> {len(learned.library)} skills")
    return "\n".join(lines)
