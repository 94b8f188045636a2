"""``demoskill library``: look into a skill library saved on disk.

    demoskill library show DIR                 a table of the skills
    demoskill library plot DIR [--out PNG]     the figure of demoskill.viz.library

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
    show.add_argument("directory", metavar="DIR", help="the library directory")
    show.set_defaults(func=run_show)
    plot = actions.add_parser("plot", help="draw the skills and the tasks they came from")
    plot.add_argument("directory", metavar="DIR", help="the library directory")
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


def run_show(args: argparse.Namespace) -> int:
    print(skill_table(SkillLibrary.load(args.directory)))
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from demoskill.viz._save import figure_format
    from demoskill.viz.library import plot_library

    out = Path(args.out) if args.out else Path(args.directory) / "library.png"
    figure_format(out)  # a bad suffix fails before the library is read
    library = SkillLibrary.load(args.directory)
    plot_library(library, out)
    print(f"wrote {out}")
    return 0
