"""Single-field edits of a library manifest and of a saved task's ``task.json``: every one is
read back as the valid value it is or refused with one :class:`DemoskillError` naming the file
and the field; never a traceback.

The default run draws edits with hypothesis; the slow run makes every edit of
:data:`fuzz.HOSTILE_VALUES` at every pattern of field (``fuzz.edit_paths``) and counts them.
"""

from __future__ import annotations

import json
import shutil
import traceback
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import demoskill
from demoskill.exceptions import DemoskillError

from .fuzz import (
    HOSTILE_VALUES,
    all_paths,
    build_library,
    build_task,
    describe,
    edit_paths,
    edited,
    run_cli,
    scene_file,
    write_json,
)

#: JSON values hypothesis may put in place of a field, besides the hostile ones.
json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
    lambda inner: (
        st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=4), inner, max_size=3)
    ),
    max_leaves=6,
)
values = st.sampled_from(HOSTILE_VALUES) | json_values


@pytest.fixture(scope="module")
def originals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    root = tmp_path_factory.mktemp("fuzz")
    library = build_library(root / "library")
    task = build_task(root / "task")
    return {
        "root": root,
        "library": library,
        "manifest": json.loads((library / "manifest.json").read_text()),
        "task": task,
        "task_json": json.loads((task / "task.json").read_text()),
        "scene": scene_file(root / "scene.json"),
    }


def library_problem(originals: dict[str, Any], document: Any, work: Path) -> str | None:
    """Write ``document`` as the manifest of a copy of the library; run ``library show`` and
    ``replay`` on it. A traceback or a multi-line error is returned, ``None`` if all is well."""
    if not work.exists():
        shutil.copytree(originals["library"], work)
    write_json(work / "manifest.json", document)
    for argv in (
        ["library", "show", "--library", str(work)],
        ["replay", "--library", str(work), "--scene", str(originals["scene"]), "--quiet"],
    ):
        status, err = run_cli(argv)
        if status not in (0, 2) or (status == 2 and err.strip().count("\n")):
            return f"{argv[0]} status {status}:\n{err}"
    return None


def task_problem(originals: dict[str, Any], document: Any, work: Path) -> str | None:
    """Write ``document`` as the ``task.json`` of a copy of the task; load it and plan it."""
    if not work.exists():
        shutil.copytree(originals["task"], work)
    write_json(work / "task.json", document)
    try:
        task = demoskill.Task.load(work)
        task.plan(demoskill.Scene.load(originals["scene"]))
    except DemoskillError as exc:
        if str(exc).count("\n"):
            return f"multi-line error: {exc}"
    except Exception:
        return traceback.format_exc()
    return None


#: Which check reads back an edit of each original document.
PROBLEM = {"manifest": library_problem, "task_json": task_problem}


@pytest.mark.parametrize("which", list(PROBLEM))
@settings(max_examples=15, deadline=None, suppress_health_check=list(HealthCheck))
@given(data=st.data())
def test_field_edits_never_give_a_traceback(
    originals: dict[str, Any], which: str, data: Any
) -> None:
    document = originals[which]
    path = data.draw(st.sampled_from(all_paths(document)), label="path")
    value = data.draw(values, label="value")
    problem = PROBLEM[which](
        originals, edited(document, path, value), originals["root"] / f"edited-{which}"
    )
    assert problem is None, f"{describe(path, value)}: {problem}"


@pytest.mark.slow
@pytest.mark.parametrize("which", list(PROBLEM))
def test_every_single_field_edit(originals: dict[str, Any], which: str) -> None:
    document = originals[which]
    check = PROBLEM[which]
    work = originals["root"] / f"every-{which}"
    problems, n_edits = [], 0
    for path in edit_paths(document):
        for value in HOSTILE_VALUES:
            n_edits += 1
            problem = check(originals, edited(document, path, value), work)
            if problem is not None:
                problems.append(f"{describe(path, value)}: {problem}")
    print(f"{which}: {n_edits} edits, {len(problems)} tracebacks")
    assert not problems, "\n".join(problems[:5])
