"""Single-field edits of the JSON files demoskill reads back, and the CLI run on each one.

An *edit* replaces one value of a document (a leaf or a whole object or list) by a hostile
value, or deletes one key. :func:`edit_paths` lists every place an edit can go, one per
*pattern* (the path with list indices and free-form keys replaced by ``*``), so that the
thousands of DMP fields of a library do not drown out the rest; :func:`all_paths` lists every
place.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import sys
import traceback
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

import demoskill
from demoskill.cli import main
from demoskill.exceptions import DemoskillError
from demoskill.segment.result import ChainSummary, Segmentation

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from synthetic_tasks import pick_place_task, random_scene

#: What an edit puts in place of a value (``DELETE``: the key is removed).
DELETE = object()
HOSTILE_VALUES: tuple[Any, ...] = (
    DELETE,
    None,
    "zz",
    "",
    10**30,
    -5,
    0,
    1.5,
    float("nan"),
    float("inf"),
    True,
    [],
    [None],
    {},
    {"tuple": "zz"},
)

#: Keys whose values are free-form names (frame names, file names), replaced by ``*``.
_FREE_KEYS = ("files", "frames", "evidence", "objects", "metadata", "decisions", "known_skills")

Path_ = tuple[str | int, ...]


#: A chain's summary as a sampler run records it (traces per sweep), for every segmentation.
CHAIN = ChainSummary(
    seed=7,
    log_likelihood=-12.5,
    n_skills=4,
    log_likelihood_trace=np.array([-20.0, -12.5]),
    n_skills_trace=np.array([5, 4]),
    log_posterior=-30.25,
)


def sampled(seg: Segmentation, settings: dict[str, Any] | None = None) -> Segmentation:
    """``seg`` with :data:`CHAIN` as its best chain (as :func:`demoskill.learn` would keep)."""
    return Segmentation(seg.demos, (CHAIN,), 0, settings or {})


def build_library(path: Path) -> Path:
    """A library of two learned tasks (frames, PoseDMPs, a chain summary each), the second
    recognising a skill."""
    demos, seg = pick_place_task(1, n_demos=2)
    library = demoskill.SkillLibrary.open(path)
    library.add(demoskill.learn(demos, segmentation=sampled(seg), name="first"))
    demos, seg = pick_place_task(2, n_demos=2)
    seg = sampled(seg, {"known_skills": {"0": 0}})
    library.add(demoskill.learn(demos, segmentation=seg, name="second"))
    return path


def build_task(path: Path) -> Path:
    """A saved task folder (``task.json`` + arrays)."""
    demos, seg = pick_place_task(3, n_demos=2)
    demoskill.learn(demos, segmentation=sampled(seg), name="saved").save(path)
    return path


def scene_file(path: Path) -> Path:
    random_scene(np.random.default_rng(8)).save(path)
    return path


def _walk(value: Any, path: Path_, pattern: tuple[str, ...]) -> Iterator[tuple[Path_, tuple]]:
    yield path, pattern
    free = bool(path) and path[-1] in _FREE_KEYS
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _walk(item, (*path, key), (*pattern, "*" if free else key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _walk(item, (*path, i), (*pattern, "*"))


def all_paths(document: Any) -> list[Path_]:
    """Every value of ``document`` (the root excluded), depth first."""
    return [p for p, _ in _walk(document, (), ()) if p]


def edit_paths(document: Any) -> list[Path_]:
    """The first path of every pattern of ``document``."""
    first: dict[tuple, Path_] = {}
    for path, pattern in _walk(document, (), ()):
        if path:
            first.setdefault(pattern, path)
    return list(first.values())


def edited(document: Any, path: Path_, value: Any) -> Any:
    """A copy of ``document`` with the value at ``path`` replaced (or deleted)."""
    out = copy.deepcopy(document)
    parent = out
    for key in path[:-1]:
        parent = parent[key]
    if value is DELETE:
        del parent[path[-1]]
    else:
        parent[path[-1]] = copy.deepcopy(value)
    return out


def describe(path: Path_, value: Any) -> str:
    where = "".join(f"[{k}]" if isinstance(k, int) else f".{k}" for k in path).lstrip(".")
    return f"{where} = {'(deleted)' if value is DELETE else repr(value)[:40]}"


def run_cli(argv: list[str]) -> tuple[int, str]:
    """``demoskill.cli.main(argv)``: its exit status and standard error. An exception that
    escapes ``main`` (a bug: anything but a DemoskillError) is returned as status ``-1`` and
    its traceback."""
    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(argv)
    except DemoskillError as exc:  # main prints these; one escaping would be a bug too
        return -1, f"DemoskillError escaped main: {exc}"
    except Exception:
        return -1, traceback.format_exc()
    return int(status), err.getvalue()


def write_json(path: Path, document: Any) -> None:
    path.write_text(json.dumps(document, indent=1))
