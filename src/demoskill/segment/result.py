"""The result of segmentation: :class:`Segmentation` and its JSON form.

A segment is a maximal run of equal labels. ``start`` is the first row of the run and ``end`` is
one past its last row (Python slice convention: ``values[start:end]``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from demoskill._atomic import write_text_atomic
from demoskill._fields import Fields, read_json
from demoskill._json import jsonable
from demoskill.exceptions import SegmentationError

SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Segment:
    """Rows ``start:end`` (end exclusive) of one demonstration, performed by skill ``skill``."""

    start: int
    end: int
    skill: int

    def to_dict(self) -> dict[str, int]:
        return {"start": self.start, "end": self.end, "skill": self.skill}


def segments_from_labels(labels: Sequence[int] | np.ndarray) -> tuple[Segment, ...]:
    """Split a label sequence into its maximal constant runs.

    >>> segments_from_labels([2, 2, 0, 0, 0, 2])
    (Segment(start=0, end=2, skill=2), Segment(start=2, end=5, skill=0), Segment(start=5, end=6, skill=2))
    """  # noqa: E501
    labels = np.asarray(labels, dtype=int)
    if labels.ndim != 1 or labels.size == 0:
        raise SegmentationError(f"labels must be a non-empty 1-D sequence; got {labels.shape}")
    cuts = np.flatnonzero(np.diff(labels)) + 1
    starts = np.concatenate([[0], cuts])
    ends = np.concatenate([cuts, [labels.size]])
    return tuple(Segment(int(s), int(e), int(labels[s])) for s, e in zip(starts, ends, strict=True))


@dataclass(frozen=True, eq=False)
class DemoSegmentation:
    """Labels of one demonstration, one per input row, and the segments they form."""

    name: str
    labels: np.ndarray

    def __post_init__(self) -> None:
        labels = np.array(self.labels, dtype=np.int64, copy=True)
        if labels.ndim != 1 or labels.size == 0:
            raise SegmentationError(f"labels of {self.name!r} must be a non-empty 1-D array")
        labels.flags.writeable = False
        object.__setattr__(self, "labels", labels)

    @property
    def segments(self) -> tuple[Segment, ...]:
        return segments_from_labels(self.labels)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "labels": self.labels.tolist(),
            "segments": [s.to_dict() for s in self.segments],
        }


def padded_modes(modes: Sequence[np.ndarray], n_rows: Sequence[int]) -> list[np.ndarray]:
    """Each demo's modes (one per AR step) as one entry per input row: the first ``r``
    conditioning rows copy the first mode."""
    return [
        np.concatenate([np.full(n - z.size, z[0]), z]).astype(np.int64)
        for z, n in zip(modes, n_rows, strict=True)
    ]


def compact_labels(labels: Sequence[np.ndarray]) -> tuple[list[np.ndarray], dict[int, int]]:
    """Labels renumbered ``0..K-1`` by first appearance over all sequences, and the map
    ``old id -> new id`` (ids no row carries are dropped)."""
    mapping: dict[int, int] = {}
    for lab in labels:
        for k in np.asarray(lab).tolist():
            mapping.setdefault(int(k), len(mapping))
    out = [np.array([mapping[int(k)] for k in np.asarray(lab)], dtype=np.int64) for lab in labels]
    return out, mapping


@dataclass(frozen=True, eq=False)
class ChainSummary:
    """What one MCMC chain produced: its seed, final scores and traces per sweep.

    ``log_likelihood`` is :math:`\\log p(y \\mid F, \\theta, \\eta)` of the final state and
    ``log_posterior`` its collapsed log posterior (:mod:`demoskill.segment.posterior`).
    ``log_likelihood_trace`` holds that likelihood after every ``settings["trace_every"]``-th
    sweep and after the last (``sampler.trace_sweeps``); ``n_skills_trace`` ``K+`` after every
    sweep.
    """

    seed: int
    log_likelihood: float
    n_skills: int
    log_likelihood_trace: np.ndarray = field(default_factory=lambda: np.zeros(0))
    n_skills_trace: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    log_posterior: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "seed": int(self.seed),
            "log_likelihood": float(self.log_likelihood),
            "log_posterior": None if self.log_posterior is None else float(self.log_posterior),
            "n_skills": int(self.n_skills),
            "log_likelihood_trace": np.asarray(self.log_likelihood_trace, float).tolist(),
            "n_skills_trace": np.asarray(self.n_skills_trace, int).tolist(),
        }

    @classmethod
    def from_dict(
        cls, data: Mapping[str, Any], source: Any = "chain", where: str = ""
    ) -> ChainSummary:
        """Inverse of :meth:`to_dict`, every field checked (errors name ``source`` and the
        field under ``where``)."""
        fields = source if isinstance(source, Fields) else Fields(source, SegmentationError)
        fields.check(data, "object", where or "chain")
        posterior = fields.number(data, "log_posterior", where, False, nullable=True, default=None)
        trace = _optional_array(fields.numbers, data, "log_likelihood_trace", where)
        return cls(
            seed=fields.integer(data, "seed", where, 0),
            log_likelihood=fields.number(data, "log_likelihood", where, finite=False),
            n_skills=fields.integer(data, "n_skills", where, 0, default=0),
            log_likelihood_trace=trace,
            n_skills_trace=_optional_array(fields.integers, data, "n_skills_trace", where, low=0),
            log_posterior=posterior,
        )


def _optional_array(read: Any, data: Mapping[str, Any], key: str, where: str, **kw: Any) -> Any:
    if key not in data:
        return np.zeros(0, dtype=np.int64 if "low" in kw else float)
    return read(data, key, where, **kw)


@dataclass(frozen=True, eq=False)
class Segmentation:
    """Skills and segments of a set of demonstrations.

    Attributes
    ----------
    demos : tuple of DemoSegmentation
        One per demonstration, in input order; ``labels`` has one entry per input row.
    chains : tuple of ChainSummary
        Every chain that was run (empty for a segmentation given by hand).
    best_chain : int
        Index into ``chains`` of the chain these labels come from (``-1`` if none).
    settings : dict
        The estimator settings and seed that produced it.
    """

    demos: tuple[DemoSegmentation, ...]
    chains: tuple[ChainSummary, ...] = ()
    best_chain: int = -1
    settings: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "demos", tuple(self.demos))
        object.__setattr__(self, "chains", tuple(self.chains))

    # -- construction --------------------------------------------------------------------
    @classmethod
    def from_labels(
        cls,
        labels: Sequence[Sequence[int] | np.ndarray],
        names: Sequence[str] | None = None,
        **kwargs: Any,
    ) -> Segmentation:
        """A segmentation from per-demonstration label sequences (e.g. ground truth)."""
        names = list(names) if names is not None else [f"demo{i}" for i in range(len(labels))]
        if len(names) != len(labels):
            raise SegmentationError(f"{len(labels)} label sequences for {len(names)} names")
        demos = tuple(
            DemoSegmentation(n, np.asarray(lab)) for n, lab in zip(names, labels, strict=True)
        )
        return cls(demos, **kwargs)

    # -- queries -------------------------------------------------------------------------
    @property
    def labels(self) -> list[np.ndarray]:
        """Label arrays, one per demonstration."""
        return [d.labels for d in self.demos]

    @property
    def skills(self) -> tuple[int, ...]:
        """Sorted ids of the skills used by at least one demonstration."""
        return tuple(sorted({int(k) for d in self.demos for k in np.unique(d.labels)}))

    @property
    def n_skills(self) -> int:
        return len(self.skills)

    def segments(self, demo: int) -> tuple[Segment, ...]:
        """Segments of demonstration number ``demo``."""
        return self.demos[demo].segments

    def check_matches(self, demos: Sequence[Any]) -> None:
        """Raise :class:`SegmentationError` unless there is one label per row of each demo."""
        if len(demos) != len(self.demos):
            raise SegmentationError(
                f"segmentation has {len(self.demos)} demonstrations; {len(demos)} were given"
            )
        for i, (seg, demo) in enumerate(zip(self.demos, demos, strict=True)):
            if seg.labels.size != demo.n_steps:
                raise SegmentationError(
                    f"demos[{i}] ({demo.name!r}) has {demo.n_steps} rows but the segmentation "
                    f"has {seg.labels.size} labels for it"
                )

    # -- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON form of DESIGN.md."""
        return {
            "schema_version": SCHEMA_VERSION,
            "demos": [d.to_dict() for d in self.demos],
            "skills": list(self.skills),
            "chains": [c.to_dict() for c in self.chains],
            "best_chain": int(self.best_chain),
            "settings": jsonable(dict(self.settings)),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], source: str = "segmentation") -> Segmentation:
        """Inverse of :meth:`to_dict`, every field checked; errors name ``source`` and the
        field (``demos[1].labels[7]``). The ``segments`` and ``skills`` it lists are derived
        from the labels and not read."""
        fields = Fields(source, SegmentationError)
        if not isinstance(data, Mapping):
            raise SegmentationError(f"{source}: a segmentation is a JSON object")
        version = fields.integer(data, "schema_version", "", default=SCHEMA_VERSION)
        if version > SCHEMA_VERSION:
            raise SegmentationError(
                f"{source}: schema version {version} is newer than this demoskill "
                f"understands ({SCHEMA_VERSION})"
            )
        demos = []
        for i, entry in enumerate(fields.items(data, "demos", "object", "")):
            at = f"demos[{i}]"
            labels = fields.integers(entry, "labels", at)
            if labels.size == 0:
                raise fields.error(f"{at}.labels", "is empty; expected one label per row")
            demos.append(DemoSegmentation(fields.get(entry, "name", "string", at), labels))
        chains = tuple(
            ChainSummary.from_dict(c, fields, f"chains[{j}]")
            for j, c in enumerate(fields.optional(data, "chains", "list", "", []))
        )
        best = fields.integer(data, "best_chain", "", -1, len(chains) - 1, default=-1)
        settings = fields.optional(data, "settings", "object", "", {})
        return cls(tuple(demos), chains, best, dict(settings))

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the JSON form to ``path`` atomically (temporary file, then rename)."""
        write_text_atomic(path, json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Segmentation:
        """Read the JSON form written by :meth:`save`; errors name the file and the field."""
        path = Path(path)
        return cls.from_dict(read_json(path, "segmentation", SegmentationError), str(path))


def merge_short_segments(segmentation: Segmentation, min_rows: int = 2) -> Segmentation:
    """Give every segment shorter than ``min_rows`` the skill of the segment before it.

    (The first segment of a demonstration takes the skill of the one after it.) A DMP needs at
    least two samples, and a one-row segment between two long ones is a boundary artefact of
    the sampler rather than a skill. Returns a new Segmentation with the same chains; its
    ``settings["merged_short_segments"]`` counts the segments that were merged, and a
    ``settings["known_skills"]`` map (label -> library id) keeps only the labels still used.
    """
    demos, merged = [], 0
    for demo in segmentation.demos:
        labels = np.array(demo.labels, copy=True)
        while True:
            segs = segments_from_labels(labels)
            short = [k for k, s in enumerate(segs) if s.end - s.start < min_rows]
            if len(segs) < 2 or not short:
                break
            k = short[0]
            seg = segs[k]
            labels[seg.start : seg.end] = labels[seg.start - 1] if k > 0 else labels[seg.end]
            merged += 1
        demos.append(DemoSegmentation(demo.name, labels))
    settings = {**dict(segmentation.settings), "merged_short_segments": merged}
    if "known_skills" in settings:
        used = {int(k) for d in demos for k in np.unique(d.labels)}
        known = dict(settings["known_skills"])
        settings["known_skills"] = {k: v for k, v in known.items() if int(k) in used}
    return Segmentation(tuple(demos), segmentation.chains, segmentation.best_chain, settings)


def labels_for_rows(
    segmentation: Segmentation, modelled: Sequence[Any], inputs: Sequence[Any]
) -> Segmentation:
    """Carry the labels of (resampled) demonstrations ``modelled`` back to the rows of
    ``inputs``: each input row takes the label of the modelled row nearest in time.

    When ``modelled`` is ``inputs`` the labels are kept and the input names are used.
    """
    demos = []
    for seg, mod, inp in zip(segmentation.demos, modelled, inputs, strict=True):
        labels = seg.labels
        if mod is not inp:
            idx = np.searchsorted(mod.times, inp.times)
            idx = np.clip(idx, 1, mod.times.size - 1)
            left_closer = (inp.times - mod.times[idx - 1]) <= (mod.times[idx] - inp.times)
            labels = labels[np.where(left_closer, idx - 1, idx)]
        demos.append(DemoSegmentation(inp.name or seg.name, labels))
    return Segmentation(
        tuple(demos), segmentation.chains, segmentation.best_chain, segmentation.settings
    )
