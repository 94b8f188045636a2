"""What every benchmark records beside its numbers: the commit measured and the versions.

The scripts are run as ``python benchmarks/NAME.py``, so this folder is on ``sys.path`` and they
import this module as ``_common``.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def git(*argv: str) -> str:
    """Run ``git`` in the repository root; its output, stripped."""
    return subprocess.run(
        ["git", *argv], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()


def git_commit() -> str:
    """The checked-out commit, or ``"unknown"`` outside a git checkout."""
    try:
        return git("rev-parse", "HEAD")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def environment(packages: tuple[str, ...]) -> dict:
    """Commit (and whether the work tree has changes), Python, platform, CPUs, load and the
    versions of ``packages`` (``None`` for one not installed)."""
    try:
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain"))
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = "unknown", None
    versions = {}
    for package in packages:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "commit": commit,
        "dirty": dirty,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg(),
        "versions": versions,
    }


def environment_lines(record: dict) -> list[str]:
    """:func:`environment`'s ``record`` as the lines a benchmark prints before its table."""
    dirty = {True: " (work tree has changes)", False: "", None: ""}[record["dirty"]]
    load = ", ".join(f"{x:.2f}" for x in record["load_average"])
    versions = ", ".join(f"{k} {v or 'not installed'}" for k, v in record["versions"].items())
    return [
        f"commit {record['commit']}{dirty}",
        f"python {record['python']} on {record['platform']}, {record['cpus']} CPUs, "
        f"load average {load} (1, 5, 15 min)",
        f"versions: {versions}",
    ]


def segmenter_from_args(preset: str, model: str):
    """The experiments' ``segmenter``: the preset's name (``--segmenter``), or with ``--model``
    (JSON settings) a configured copy of that preset (``BPARHMM.set_params``)."""
    import json

    from demoskill.experiments.runner import make_segmenter

    overrides = json.loads(model)
    return make_segmenter(preset).set_params(**overrides) if overrides else preset
