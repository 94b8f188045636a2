"""Figures and ``report.md`` of Experiment 2 (:mod:`demoskill.experiments.library`)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from demoskill.demo import Demonstration
from demoskill.experiments.report import MarkdownReport, StageTimer, segmenter_row
from demoskill.viz._save import save_figure

NEW_SKILL_COLOUR = (0.75, 0.75, 0.75)


def write_figures(
    out: Path,
    demos: Sequence[Demonstration],
    results: Mapping[str, Any],
) -> dict[str, str]:
    """One figure per library variant: per seed, the expected library skill of every true
    segment (upper bar) and the estimated segmentation coloured by library skill (lower bar;
    grey: a new skill; red edge: an estimated segment not recognised)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figures = {}
    for name, variant in results["variants"].items():
        runs = variant["runs"]
        ids = [s["id"] for s in variant["library"]["skills"]]
        colours = {k: plt.get_cmap("tab10")(i % 10) for i, k in enumerate(ids)}
        fig, ax = plt.subplots(figsize=(9, 0.55 * len(runs) + 1.2))
        for row, (demo, run) in enumerate(zip(demos, runs, strict=True)):
            y = len(runs) - 1 - row
            t = demo.times
            for s in run["segments"]:
                t0, t1 = t[s["start"]], t[min(s["end"], t.size - 1)]
                ax.barh(y + 0.2, t1 - t0, left=t0, height=0.35,
                        color=colours[s["expected_skills"][0]])  # fmt: skip
            for s in run["estimated_segments"]:
                t0, t1 = t[s["start"]], t[min(s["end"], t.size - 1)]
                got = s["library_skill"]
                ax.barh(y - 0.2, t1 - t0, left=t0, height=0.35,
                        color=NEW_SKILL_COLOUR if got is None else colours[got],
                        edgecolor="red" if not s["recognised"] else "none")  # fmt: skip
        ax.set_yticks(range(len(runs)))
        ax.set_yticklabels([f"seed {i}" for i in reversed(range(len(runs)))])
        ax.set_xlabel("time (s)")
        handles = [
            plt.Rectangle((0, 0), 1, 1, color=colours[s["id"]], label=f"{s['id']}: {s['name']}")
            for s in variant["library"]["skills"]
        ]
        handles.append(plt.Rectangle((0, 0), 1, 1, color=NEW_SKILL_COLOUR, label="new skill"))
        ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4,
                  fontsize=8)  # fmt: skip
        ax.set_title(f"library '{name}': expected (upper) and estimated (lower) library skill")
        fig.tight_layout()
        figures[name] = f"segmentation_{name}.png"
        save_figure(fig, out / figures[name], dpi=110)
        plt.close(fig)
    return figures


def write_report(out: Path, results: Mapping[str, Any], timer: StageTimer) -> Path:
    """``report.md``: protocol, per variant the per-seed recognition table and the figure."""
    settings, report = results["settings"], MarkdownReport("Experiment 2: a skill library", out)
    report.paragraph(
        "Niekum et al. (2012), section V-B. A library of skills is given; one new scripted "
        "pick-and-place demonstration in a random configuration is learned with it "
        "(`demoskill.learn([demo], library=library)`). Its segments are the demonstrator's true "
        "steps; a segment is *recognised* when the label covering most of its rows (majority "
        "overlap) is the step's library skill. Repeated over "
        f"{settings['seeds']} seeds (configuration and sampler seed), {settings['chains']} "
        f"chains x {settings['iters']} sweeps each. Segmenter "
        f"{segmenter_row(results)[1]} (`--segmenter`; also Experiment 1's learn when it runs "
        "here)."
    )
    report.bullets(
        [
            "`given`: the library is one pre-segmented demonstration (Experiment 1's first "
            "configuration), as the paper simulates a library: `demoskill.learn([demo], "
            "segmentation=labels)` with labels from the true phases, grouping "
            f"`{settings['grouping']}` (see `demoskill.experiments.library.LIBRARY_STEPS`), "
            "then `library.add(task)`. The labels are the one argument a user would not pass: "
            "they stand for the segmentation a library already holds.",
            "`learned`: the library Experiment 1 learned (its 5 demonstrations and their "
            "BP-AR-HMM segmentation"
            + (f", from `{settings['exp1_dir']}`)." if settings["exp1_dir"] else
               f", learned here with {settings['exp1_chains']} chains x "
               f"{settings['exp1_iters']} sweeps).")
            + " A step's expected skills: the label covering most of its rows in each library "
            "demonstration (a broad set when Experiment 1 split the step differently).",
        ]
    )  # fmt: skip
    report.video(results["figures"].get("demos_video"), "New demonstrations (2x real time)")
    for name, variant in results["variants"].items():
        _variant_section(report, name, variant, results["figures"].get(name))
    report.timings(timer)
    return report.write()


def _variant_section(
    report: MarkdownReport, name: str, variant: Mapping[str, Any], figure: str | None
) -> None:
    """One library variant: its skills, the per-seed recognition table, its figure."""
    report.heading(f"Library `{name}`")
    skills = ", ".join(f"{s['id']} {s['name']} ({s['steps']} steps)"
                       for s in variant["library"]["skills"])  # fmt: skip
    report.paragraph(
        f"Library skills: {skills}. Expected skill per step: "
        + ", ".join(
            f"{k} -> {'/'.join(map(str, v))}" for k, v in variant["library"]["expected"].items()
        )
        + f". **Every segment recognised in {variant['seeds_all_recognised']} of "
        f"{len(variant['runs'])} seeds; {variant['recognition_rate']:.0%} of all segments.**"
    )
    report.records(variant["runs"], {
        "seed": "seed_index", "segments": lambda r: len(r["segments"]),
        "expected": lambda r: " ".join("/".join(map(str, x["expected_skills"]))
                                       for x in r["segments"]),
        "recognised as": lambda r: " ".join(
            "new" if x["library_skill"] is None else str(x["library_skill"])
            for x in r["segments"]),
        "rate": lambda r: f"{r['recognition_rate']:.0%}", "all": "all_recognised",
        "estimated segments": lambda r: len(r["estimated_segments"]),
        "all estimated": "estimated_all_recognised", "wall s": "wall_time_s",
    })  # fmt: skip
    report.paragraph(
        "*Estimated segments*, the stricter view: every estimated segment (fragments at a "
        "boundary too) against the true step covering most of its rows; all recognised in "
        f"{variant['seeds_all_estimated_recognised']} of {len(variant['runs'])} seeds."
    )
    if figure is not None:
        report.figure(report.directory / figure, f"Library '{name}': by seed")
