"""Resource limits on what demoskill reads and runs, and how to raise them.

Each limit has a default and an environment variable that replaces it (read every time the
limit is checked, so it applies to the command line and to Python code alike, and a test can
set it for one call). The error that a limit raises names its variable. ``docs/reliability.md``
lists the limits with their reasons.

- the unpacked bytes of the arrays in one archive: 1 GiB (``DEMOSKILL_MAX_ARCHIVE_BYTES``);
- AR regressors (channels x AR order) per AR step of the data: 1
  (``DEMOSKILL_MAX_REGRESSORS_PER_STEP``);
- worker processes: the CPUs this process may use (``DEMOSKILL_MAX_JOBS``).
"""

from __future__ import annotations

import math
import os

from demoskill.exceptions import DemoskillError

ARCHIVE_BYTES_VARIABLE = "DEMOSKILL_MAX_ARCHIVE_BYTES"
REGRESSORS_VARIABLE = "DEMOSKILL_MAX_REGRESSORS_PER_STEP"
JOBS_VARIABLE = "DEMOSKILL_MAX_JOBS"

#: Unpacked bytes of all arrays of one ``.npz`` archive (a demonstration, a task's or a
#: library's array file): 1 GiB is 134 million float64 numbers, an hour of 8 channels at
#: 100 Hz is 23 MB. A "zip bomb" (3 GB from a 2.9 MB file) is refused before it is unpacked.
DEFAULT_MAX_ARCHIVE_BYTES = 1 << 30

#: Channels x AR order (the regressors of one skill's VAR model) per AR step of all the
#: demonstrations together: with fewer steps than regressors a skill's dynamics are not
#: determined by the data (least squares needs at least as many equations as unknowns), and
#: the sampler's (D r)^2 statistics per skill would cost memory for nothing.
DEFAULT_MAX_REGRESSORS_PER_STEP = 1.0


def _number(variable: str, default: float, integer: bool) -> float:
    text = os.environ.get(variable, "").strip()
    if not text:
        return default
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0 or (integer and value != int(value)):
        kind = "a positive integer" if integer else "a positive number"
        raise DemoskillError(f"environment variable {variable}={text!r}: expected {kind}")
    return int(value) if integer else value


def max_archive_bytes() -> int:
    """Largest number of unpacked bytes one archive may hold (:data:`ARCHIVE_BYTES_VARIABLE`,
    e.g. ``4e9``; default :data:`DEFAULT_MAX_ARCHIVE_BYTES`)."""
    return int(_number(ARCHIVE_BYTES_VARIABLE, DEFAULT_MAX_ARCHIVE_BYTES, integer=True))


def max_regressors_per_step() -> float:
    """Largest ratio of AR regressors (channels x order) to AR steps
    (:data:`REGRESSORS_VARIABLE`; default :data:`DEFAULT_MAX_REGRESSORS_PER_STEP`)."""
    return _number(REGRESSORS_VARIABLE, DEFAULT_MAX_REGRESSORS_PER_STEP, integer=False)


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the system has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def max_jobs() -> int:
    """Most worker processes to start (:data:`JOBS_VARIABLE`; default :func:`available_cpus`).

    Asking for more workers than this (``n_jobs``, ``--jobs``) starts this many: the results
    do not depend on the number of workers, only the memory and the time do.
    """
    return int(_number(JOBS_VARIABLE, available_cpus(), integer=True))


def worker_count(jobs: int | None = None, n_tasks: int | None = None) -> int:
    """The worker processes to start for ``n_tasks`` independent tasks (chains, trials).

    ``jobs`` (default :func:`available_cpus`), at most one per task and at most
    :func:`max_jobs`: the one rule of the segmenter's chains and the experiments' workers.

    Parameters
    ----------
    jobs : int, optional
        The workers asked for (``n_jobs``, ``--jobs``), validated by the caller (>= 1).
    n_tasks : int, optional
        How many tasks there are; default no bound from them.
    """
    wanted = available_cpus() if jobs is None else int(jobs)
    cap = max_jobs() if n_tasks is None else min(max_jobs(), int(n_tasks))
    return max(1, min(wanted, cap))


def format_bytes(n: float) -> str:
    """``n`` bytes as ``3.2 GB`` (powers of 1000)."""
    for unit in ("bytes", "kB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.3g} {unit}"
        n /= 1000
    return f"{n} bytes"  # pragma: no cover
