"""Markdown reports and stage timings shared by the experiments.

An experiment builds a :class:`MarkdownReport` (headings, paragraphs, tables, figure links) and
times its stages with a :class:`StageTimer`, which also prints one line per stage on standard
error so that a long run shows what it is doing. The report ends with the timing table, so every
report says how long each stage took and how loaded the machine was.
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from demoskill._atomic import write_text_atomic


def _cell(value: Any) -> str:
    """One table cell: floats with 3 significant digits, booleans as yes/no, pipes escaped."""
    if isinstance(value, bool):
        text = "yes" if value else "no"
    elif isinstance(value, float):
        text = f"{value:.3g}"
    elif value is None:
        text = "–"
    else:
        text = str(value)
    return text.replace("|", "\\|").replace("\n", " ")


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """A GitHub-flavoured Markdown table.

    Parameters
    ----------
    headers : sequence of str
        Column titles.
    rows : sequence of sequences
        One sequence of cells per row, each as long as ``headers``.

    Raises
    ------
    ValueError
        If a row has a different number of cells than ``headers`` (a bug in the caller).
    """
    lines = ["| " + " | ".join(_cell(h) for h in headers) + " |"]
    lines.append("|" + "|".join("---" for _ in headers) + "|")
    for i, row in enumerate(rows):
        if len(row) != len(headers):
            raise ValueError(f"table row {i} has {len(row)} cells for {len(headers)} columns")
        lines.append("| " + " | ".join(_cell(c) for c in row) + " |")
    return "\n".join(lines)


def load_average() -> tuple[float, float, float] | None:
    """The 1, 5 and 15 minute load averages, or ``None`` where the OS does not report them."""
    try:
        return os.getloadavg()
    except (AttributeError, OSError):
        return None


@dataclass
class StageTimer:
    """Wall-clock time of named stages, with a progress line per stage on ``stream``.

    Use ``with timer.stage("segment"): ...``; a stage entered twice accumulates. Stage lines
    look like ``[demoskill] segment ...`` then ``[demoskill] segment done in 12.3 s``.

    Parameters
    ----------
    verbose : bool
        Print the stage lines (``False`` for ``--quiet``).
    stream : file, optional
        Where to print; standard error by default.
    """

    verbose: bool = True
    stream: TextIO | None = None
    seconds: dict[str, float] = field(default_factory=dict)
    load_before: dict[str, tuple[float, float, float] | None] = field(default_factory=dict)
    _start: float = field(default_factory=time.perf_counter)

    def say(self, message: str) -> None:
        """Print ``message`` as a progress line (nothing when not verbose)."""
        if self.verbose:
            print(f"[demoskill] {message}", file=self.stream or sys.stderr, flush=True)

    @contextlib.contextmanager
    def stage(self, name: str, detail: str = "") -> Iterator[None]:
        """Time the block as stage ``name``; ``detail`` is shown on the start line."""
        self.say(f"{name} {detail}".rstrip() + " ...")
        self.load_before.setdefault(name, load_average())
        began = time.perf_counter()
        try:
            yield
        finally:
            elapsed = time.perf_counter() - began
            self.seconds[name] = self.seconds.get(name, 0.0) + elapsed
            self.say(f"{name} done in {elapsed:.1f} s")

    @property
    def total(self) -> float:
        """Seconds since the timer was created."""
        return time.perf_counter() - self._start

    def rows(self) -> list[list[Any]]:
        """Table rows: stage, seconds, share of the total, 1-minute load when it began."""
        total = max(self.total, 1e-12)
        rows: list[list[Any]] = []
        for name, seconds in self.seconds.items():
            load = self.load_before.get(name)
            rows.append(
                [name, round(seconds, 2), f"{100 * seconds / total:.0f} %", _load_cell(load)]
            )
        rows.append(["total (wall)", round(self.total, 2), "100 %", _load_cell(load_average())])
        return rows

    def to_dict(self) -> dict[str, float]:
        """``{stage: seconds}`` rounded to milliseconds."""
        return {name: round(seconds, 3) for name, seconds in self.seconds.items()}


def _load_cell(load: tuple[float, float, float] | None) -> str:
    return "n/a" if load is None else f"{load[0]:.2f}"


class MarkdownReport:
    """A Markdown document built piece by piece and written atomically.

    Parameters
    ----------
    title : str
        The level-1 heading.
    directory : path
        The folder the report is written to; figure links are made relative to it.
    """

    def __init__(self, title: str, directory: str | os.PathLike[str]) -> None:
        self.directory = Path(directory)
        self._parts: list[str] = [f"# {title}"]

    def heading(self, text: str, level: int = 2) -> None:
        """A heading of ``level`` (2 = section, 3 = subsection)."""
        self._parts.append("#" * max(1, min(level, 6)) + " " + text)

    def paragraph(self, text: str) -> None:
        """A paragraph of running text (Markdown allowed)."""
        self._parts.append(text.strip())

    def bullets(self, items: Sequence[str]) -> None:
        """A bulleted list."""
        if items:
            self._parts.append("\n".join(f"- {item}" for item in items))

    def table(self, headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
        """A table (see :func:`markdown_table`)."""
        self._parts.append(markdown_table(headers, rows))

    def code(self, text: str, language: str = "") -> None:
        """A fenced code block."""
        self._parts.append(f"```{language}\n{text.rstrip()}\n```")

    def figure(self, path: str | os.PathLike[str], caption: str) -> None:
        """An image link to ``path`` (made relative to the report folder) with a caption."""
        path = Path(path)
        try:
            link = path.resolve().relative_to(self.directory.resolve()).as_posix()
        except ValueError:
            link = path.as_posix()
        self._parts.append(f"![{caption}]({link})\n\n*{caption}*")

    def records(
        self, rows: Sequence[Mapping[str, Any]], columns: Mapping[str, str | Callable[..., Any]]
    ) -> None:
        """A table with one row per record: ``columns`` maps a header to the record's key, or
        to a function of the record."""
        self.table(
            list(columns),
            [[c(r) if callable(c) else r.get(c) for c in columns.values()] for r in rows],
        )

    def video(self, files: Mapping[str, str] | None, caption: str) -> None:
        """A video: the GIF shown inline (every Markdown viewer plays it), the MP4 linked;
        nothing when there is none (a run without videos)."""
        if files is None:
            return
        self._parts.append(
            f"![{caption}]({files['gif']})\n\n*{caption}* ([MP4, full size]({files['mp4']}))"
        )

    def task_results(self, results: Mapping[str, Any], scenes: str = "scenes") -> None:
        """The results table of a task experiment: the novel ``scenes`` solved, how the
        learned task scores against the true phases, the skills, the wall time."""
        self.heading("Results")
        self.table(["measure", "value"], [
            [f"fixed novel {scenes} solved", fraction(results["novel"])],
            [f"random novel {scenes} solved", fraction(results["random"])],
            segmenter_row(results),
            *scoring_rows(results),
            ["skills; segments per demo",
             f"{len(results['skills'])}; {', '.join(map(str, results['segments_per_demo']))}"],
            ["wall time (s)", results["wall_time_s"]],
        ])  # fmt: skip

    def scoring(self, results: Mapping[str, Any]) -> None:
        """The tables of :func:`demoskill.experiments.scoring.score_task`: step boundaries, the
        skill of every demonstrator phase, and every segment's frame against the expected."""
        self.records(results["boundaries"], {
            "demo": "demo", "true step boundaries (s)": lambda b: ", ".join(
                f"{t:.1f}" for t in b["true_s"]),
            "nearest estimated - true (s)": lambda b: ", ".join(
                "–" if e is None else f"{e:+.1f}" for e in b["nearest_error_s"]),
            "all within 1 s": "all_recovered", "extra": "extra",
        })  # fmt: skip
        self.records(
            [{"phase": p, **v} for p, v in results["phase_skills"].items()],
            {"phase": "phase", "skill per demo": "skills", "same in all": "shared"},
        )
        self.records(results["frames"], {
            "demo": "demo", "seg": "segment", "end (s)": "end_s", "skill": "skill",
            "frame": "frame", "true phase": "true_phase", "expected": "expected_frame",
            "meaningful": lambda r: r["meaningful"] if r["needs_frame"] else "(one demo)",
        })  # fmt: skip

    def timings(self, timer: StageTimer, note: str = "") -> None:
        """The timing table of ``timer`` under a "Timings" heading."""
        self.heading("Timings")
        cpus = os.cpu_count() or 1
        self.paragraph(
            f"Wall-clock seconds per stage on a machine with {cpus} logical CPUs; the load "
            "column is the 1-minute load average when the stage began (a load above the CPU "
            "count means other work shared the machine, so the times are upper bounds). " + note
        )
        self.table(["stage", "seconds", "share", "load"], timer.rows())

    def text(self) -> str:
        """The document so far."""
        return "\n\n".join(self._parts) + "\n"

    def write(self, name: str = "report.md") -> Path:
        """Write the document to ``directory / name`` atomically and return the path."""
        path = self.directory / name
        write_text_atomic(path, self.text())
        return path


def fraction(summary: Mapping[str, Any]) -> str:
    """``"successes / trials"`` of a :func:`~demoskill.experiments.runner.trial_summary`."""
    return f"{summary['successes']} / {summary['trials']}"


def xy(values: Sequence[float]) -> str:
    """A position as ``(0.45, 0.15)``."""
    return "(" + ", ".join(f"{v:.2f}" for v in values) + ")"


def segmenter_row(results: Mapping[str, Any]) -> list[str]:
    """``["segmenter", text]``: the run's ``--segmenter`` and where the settings the learned
    task records (``results["segmenter_settings"]``, :meth:`BPARHMM.model_settings`) differ
    from ``BPARHMM()``'s, sampler length and speed rule aside."""
    from demoskill.segment.estimator import BPARHMM

    name, used = results["settings"]["segmenter"], results.get("segmenter_settings")
    if used is None:
        return ["segmenter", f"{name} (not used: the segmentation was given)"]
    default = BPARHMM().model_settings()
    aside = ("n_chains", "n_iter", "equalize_speed")
    changed = [f"{k}={v!r}" for k, v in used.items() if k not in aside and v != default.get(k)]
    return ["segmenter", f"{name}: " + (", ".join(changed) or "the BPARHMM() defaults")]


def scoring_rows(results: Mapping[str, Any]) -> list[list[Any]]:
    """Summary rows (measure, value) of :func:`demoskill.experiments.scoring.score_task`."""
    return [
        ["demos with every true step boundary within 1 s",
         f"{results['demos_with_boundaries_within_1s']} / {len(results['boundaries'])}"],
        ["demonstrator phases with one skill in every demo",
         f"{results['phases_with_a_shared_skill']} / {len(results['phase_skills'])}"],
        ["segments of a repeated skill without a frame / with a wrong frame",
         f"{results['frames_missing']} / {results['frames_wrong']} of {results['frames_needed']}"],
        ["demos with a frame for every segment", ", ".join(results["usable_demos"]) or "none"],
        ["frameless segments joined to the next for replay", results["replay_absorbed_segments"]],
    ]  # fmt: skip
