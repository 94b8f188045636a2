"""``demoskill library``: look into a skill library saved on disk.

    demoskill library show --library DIR                a table of the skills and tasks
    demoskill library plot --library DIR [--out PNG]    the figure of demoskill.viz.library

Both load the library with every check of :meth:`SkillLibrary.load`; a damaged library is one
line naming the file.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from demoskill.library import SkillLibrary


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "library",
        help="show or plot a skill library",
        description="Show or plot a skill library saved with SkillLibrary.save.",
    )
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    show = actions.add_parser("show", help="print a table of the skills")
    show.add_argument("--library", required=True, metavar="DIR", help="the library folder")
    show.set_defaults(func=run_show)
    plot = actions.add_parser("plot", help="draw the skills and the tasks they came from")
    plot.add_argument("--library", required=True, metavar="DIR", help="the library folder")
    plot.add_argument("--out", default=None, help="image to write (default DIR/library.png)")
    plot.set_defaults(func=run_plot)


def skill_table(library: SkillLibrary) -> str:
    """The skills as a text table: id, name, segments, steps, demonstrations, tasks, frames.

    ``steps`` is the number of time steps in the skill's statistics; ``frames`` the coordinate
    frames its segments were assigned, with counts.
    """
    header = ["id", "name", "segments", "steps", "demos", "tasks", "frames"]
    rows = [header]
    for skill in library.skills:
        frames = " ".join(f"{f}:{n}" for f, n in sorted(skill.frames.items())) or "-"
        rows.append(
            [
                str(skill.id),
                skill.name,
                str(skill.n_segments),
                str(skill.stats.n),
                str(len(skill.demonstrations)),
                ",".join(skill.tasks) or "-",
                frames,
            ]
        )
    widths = [max(len(r[c]) for r in rows) for c in range(len(header))]
    lines = ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    n_demos = sum(len(t.demos) for t in library.tasks)
    lines.insert(
        0,
        f"{len(library)} skills, {len(library.tasks)} tasks, {n_demos} demonstrations; "
        f"channels {' '.join(library.channels)}; AR order {library.order}",
    )
    return "\n".join(lines)


def task_table(library: SkillLibrary) -> str:
    """The tasks as a text table: name, demonstrations, segments, skills, frames, DMPs."""
    rows = [["task", "demos", "segments", "skills", "frames", "DMPs"]]
    for task in library.tasks:
        n_segments = sum(len(task.segmentation.segments(i)) for i in range(len(task.demos)))
        frames = "-" if task.frames is None else "detected"
        dmps = "-" if task.dmps is None else str(sum(len(d) for d in task.dmps))
        skills = " ".join(map(str, task.segmentation.skills))
        rows.append([task.name, str(len(task.demos)), str(n_segments), skills, frames, dmps])
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    return "\n".join(
        "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)).rstrip() for r in rows
    )


def run_show(args: argparse.Namespace) -> int:
    library = SkillLibrary.load(args.library)
    print(skill_table(library))
    print()
    print(task_table(library))
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from demoskill.viz._save import figure_format
    from demoskill.viz.library import plot_library

    out = Path(args.out) if args.out else Path(args.library) / "library.png"
    figure_format(out)  # a bad suffix fails before the library is read
    library = SkillLibrary.load(args.library)
    plot_library(library, out)
    print(f"wrote {out}")
    return 0
