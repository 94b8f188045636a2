"""The report of Experiment 1: the figures (paper's Figures 2, 3 and 4) and ``report.md``.

Everything the report says is read from the results dictionary that ``results.json`` holds, so
the report and the JSON can never disagree.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from demoskill.demo import Demonstration
from demoskill.experiments.report import MarkdownReport, StageTimer
from demoskill.segment.result import Segmentation

TITLE = "Experiment 1: pick and place (Niekum et al. 2012, section V-A)"


# -- figures ---------------------------------------------------------------------------------
def write_figures(
    out: Path,
    demos: Sequence[Demonstration],
    segmentation: Segmentation,
    scenes: Mapping[str, Sequence[Any]],
    novel: Sequence[Mapping[str, Any]],
) -> dict[str, Path]:
    """Write the PNG figures into ``out`` and return ``{key: path}``.

    Parameters
    ----------
    demos, segmentation
        Figure 3 (:func:`demoskill.viz.segmentation.plot_segmentation`).
    scenes : mapping of str to sequence of Scene
        Panel title -> scenes for the top view of the configurations (the paper's Figure 2).
    novel : sequence of trial records
        Those holding ``"images"`` (rendered by the trial) get a Figure 4: the start and the
        state after each executed segment, captioned with the segment's skill and frame.
    """
    from demoskill.sim.pickplace import TABLE_REGION
    from demoskill.viz.scene import (
        plot_configurations,
        plot_snapshots,
        replay_captions,
    )
    from demoskill.viz.segmentation import plot_segmentation

    figures = {
        "segmentation": out / "figure3_segmentation.png",
        "configurations": out / "configurations.png",
    }
    plot_segmentation(demos, segmentation, path=figures["segmentation"])
    plot_configurations(scenes, path=figures["configurations"], region=TABLE_REGION)
    for trial in novel:
        if "images" not in trial:
            continue
        key = f"figure4_{trial['scene']}"
        figures[key] = out / f"{key}.png"
        outcome = "success" if trial["success"] else f"failure: {trial['reason']}"
        images = trial["images"]
        plot_snapshots(
            images,
            replay_captions(trial["frames"], trial["skills"]),
            path=figures[key],
            title=f"{trial['scene']} (replaying {trial['demo_used']}): {outcome}",
            columns=min(len(images), 6),
        )
    return figures


# -- report.md -------------------------------------------------------------------------------
def write_report(
    out: Path, results: Mapping[str, Any], figures: Mapping[str, Path], timer: StageTimer
) -> Path:
    """Write ``out/report.md`` from ``results`` (the content of ``results.json``)."""
    report = MarkdownReport(TITLE, out)
    _introduction(report, results)
    _summary(report, results)
    _demonstrations(report, results, figures)
    _segmentation(report, results, figures)
    _frames(report, results)
    _novel_scenes(report, results, figures)
    _random_scenes(report, results)
    load = results["machine"]["load_average_start"]
    load_text = "n/a" if load is None else ", ".join(f"{v:.2f}" for v in load)
    report.timings(timer, note=f"Load averages when the run began (1, 5, 15 min): {load_text}.")
    return report.write()


def _xy(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in values) + ")"


def _introduction(report: MarkdownReport, results: Mapping[str, Any]) -> None:
    s = results["settings"]
    if s["segmentation"] == "truth":
        how = "**by the demonstrator's true task steps (oracle ablation: no BP-AR-HMM)**"
    else:
        how = (
            f"by the BP-AR-HMM ({s['chains']} chains x {s['iters']} sweeps, the chain with the "
            "highest collapsed log posterior; every demonstration first resampled to the median "
            "path speed, so the fast one is compared at the others' speed)"
        )
    report.paragraph(
        "A simulated Franka Panda learns to put a small red block on a larger green block from "
        "5 unsegmented demonstrations by a scripted demonstrator (the 5th repeats the 1st at a "
        f"higher speed). The demonstrations are segmented {how}; each segment gets a coordinate "
        "frame; the task is replayed through DMPs, inverse kinematics and physics in 5 fixed "
        f"novel scenes and {s['n_random']} random ones (seed {s['seed']}). Success: the red "
        "block rests on the green block's top face, inside its footprint, for 1 s after the "
        "arm is home."
    )
    report.code(results["command"], "sh")


def _summary(report: MarkdownReport, results: Mapping[str, Any]) -> None:
    novel = results["novel"]
    n_demos = len(results["demos"])
    report.heading("Results")
    report.table(
        ["measure", "value"],
        [
            ["fixed novel scenes solved", f"{sum(t['success'] for t in novel)} / {len(novel)}"],
            [
                "random novel scenes solved",
                f"{results['random_successes']} / {results['random_trials']}",
            ],
            [
                "demos with every true boundary within 1 s",
                f"{results['demos_with_boundaries_within_1s']} / {n_demos}",
            ],
            [
                "demonstrator phases with the same skill in every demo",
                f"{results['phases_with_a_shared_skill']} / {len(results['phase_skills'])}",
            ],
            [
                "segments of a repeated skill without a frame",
                f"{results['frames_missing']} of "
                f"{sum(r['needs_frame'] for r in results['frames'])}",
            ],
            [
                "frames of those segments that are not the meaningful one",
                f"{results['frames_wrong']} of "
                f"{sum(r['needs_frame'] and r['frame'] is not None for r in results['frames'])}",
            ],
            ["demonstrations usable for replay (a frame for every segment)", _usable(results)],
            [
                "segments without a frame joined to the next for replay (none usable otherwise)",
                results.get("replay_absorbed_segments", 0),
            ],
            ["skills found", len(results["skills"])],
            ["segments per demo", ", ".join(map(str, results["segments_per_demo"]))],
            ["wall time (s)", results["wall_time_s"]],
        ],
    )


def _usable(results: Mapping[str, Any]) -> str:
    incomplete = {r["demo"] for r in results["frames"] if r["frame"] is None}
    usable = [d["name"] for d in results["demos"] if d["name"] not in incomplete]
    return ", ".join(usable) or "none"


def _demonstrations(
    report: MarkdownReport, results: Mapping[str, Any], figures: Mapping[str, Path]
) -> None:
    report.heading("Demonstrations")
    report.table(
        ["demo", "red (x, y)", "green (x, y)", "speed", "steps", "duration (s)"],
        [
            [d["name"], _xy(d["red"]), _xy(d["green"]), d["speed"], d["n_steps"], d["duration_s"]]
            for d in results["demos"]
        ],
    )
    report.figure(
        figures["configurations"],
        "Block configurations seen from above (the paper's Figure 2); squares are drawn to "
        "scale, numbers pair the blocks of one scene.",
    )


def _segmentation(
    report: MarkdownReport, results: Mapping[str, Any], figures: Mapping[str, Path]
) -> None:
    report.heading("Segmentation")
    report.figure(figures["segmentation"], "Segmentation of the 5 demonstrations (Figure 3).")
    if results["chains"]:
        best = results["chains"][results["best_chain"]]
        report.paragraph(
            f"Best chain: {results['best_chain']} of {len(results['chains'])} (log posterior "
            f"{best['log_posterior']:.1f}, {best['n_skills']} skills); all chains, log "
            "posterior (skills): "
            + ", ".join(f"{c['log_posterior']:.1f} ({c['n_skills']})" for c in results["chains"])
            + "."
        )
    report.paragraph(
        "True task boundaries (the ends of: picking up the red block, the first return home, "
        "placing it on the green block) against the estimated ones: a boundary is recovered "
        "when an estimated one lies within 1 s. Extra: estimated boundaries farther than 1 s "
        "from every boundary between the demonstrator's phases (reach, descend, grasp, lift, "
        "return, ...)."
    )
    report.table(
        ["demo", "segments", "true (s)", "nearest estimated - true (s)", "all within 1 s", "extra"],
        [
            [
                b["demo"],
                len(b["estimated_s"]) + 1,
                ", ".join(f"{t:.1f}" for t in b["true_s"]),
                ", ".join("–" if e is None else f"{e:+.1f}" for e in b["nearest_error_s"]),
                b["all_recovered"],
                b["extra"],
            ]
            for b in results["boundaries"]
        ],
    )
    report.paragraph("The skill covering most of each demonstrator phase, per demonstration:")
    report.table(
        ["phase", *[d["name"] for d in results["demos"]], "same skill in all"],
        [[p, *v["skills"], v["shared"]] for p, v in results["phase_skills"].items()],
    )


def _frames(report: MarkdownReport, results: Mapping[str, Any]) -> None:
    report.heading("Coordinate frames")
    report.paragraph(
        "Cluster sizes: the size of the cluster holding the segment's endpoint in each frame "
        "(1 = a singleton, discarded). Expected: the frame of the true phase the segment "
        "completes: of the phase it stops in and the one before (the demonstration's start, in "
        "the robot frame, before the first), the one whose end point is nearer to the "
        "segment's. Segments whose skill occurs in one demonstration only cannot get a frame."
    )
    report.table(
        [
            "demo",
            "seg",
            "time (s)",
            "skill",
            "frame",
            "cluster sizes",
            "true phase",
            "expected",
            "meaningful",
        ],
        [
            [
                r["demo"],
                r["segment"],
                f"{r['start_s']:.1f}–{r['end_s']:.1f}",
                r["skill"],
                r["frame"],
                ", ".join(f"{k} {v}" for k, v in r["evidence"].items()),
                r["true_phase"],
                r["expected_frame"],
                r["meaningful"] if r["needs_frame"] else "(one demo)",
            ]
            for r in results["frames"]
        ],
    )


def _novel_scenes(
    report: MarkdownReport, results: Mapping[str, Any], figures: Mapping[str, Path]
) -> None:
    report.heading("Fixed novel scenes")
    for trial in results["novel"]:
        report.heading(f"{trial['scene']}: {'success' if trial['success'] else 'failure'}", 3)
        report.paragraph(
            f"Red block at {_xy(trial['red'])}, green block at {_xy(trial['green'])}; "
            f"replayed demonstration: {trial.get('demo_used', '–')}; outcome: {trial['reason']}."
        )
        if "frames" in trial:
            report.table(
                ["segment", "skill", "frame"],
                [
                    [k + 1, skill, frame]
                    for k, (skill, frame) in enumerate(
                        zip(trial["skills"], trial["frames"], strict=True)
                    )
                ],
            )
        key = f"figure4_{trial['scene']}"
        if key in figures:
            report.figure(
                figures[key],
                f"{trial['scene']}: the start and the state after each executed DMP, with the "
                "frame each segment used (Figure 4).",
            )


def _random_scenes(report: MarkdownReport, results: Mapping[str, Any]) -> None:
    from demoskill.sim.pickplace import MIN_SEPARATION

    report.heading("Random novel scenes")
    report.paragraph(
        f"{results['random_successes']} of {results['random_trials']} solved. Block centres "
        "are drawn independently and uniformly over the table region (dashed in the "
        f"configuration figure), at least {MIN_SEPARATION * 100:.0f} cm apart "
        "(`demoskill.sim.pickplace.random_configurations`)."
    )
    failures = [t for t in results["random"] if not t["success"]]
    if failures:
        report.table(
            ["scene", "red (x, y)", "green (x, y)", "reason"],
            [[t["scene"], _xy(t["red"]), _xy(t["green"]), t["reason"]] for t in failures],
        )
