"""A persistent, growing skill library (Niekum et al. 2012, section V-B).

:class:`SkillLibrary` keeps every skill's VAR sufficient statistics (in the library's
normalised coordinates) with the frames and segments it was seen in, and the learned tasks
(:class:`~demoskill.task.Task`: demonstrations, segmentation, frames, DMPs) they came from.
``SkillLibrary.open(DIR).add(task)`` adds a task to a library folder safely with other writers;
:meth:`SkillLibrary.save` writes a directory (``manifest.json`` + NPZ arrays) atomically and
:meth:`SkillLibrary.load` checks it. The format is described in ``docs/library.md``.
"""

from demoskill.library.model import (
    KnownFeatureStats,
    LibrarySkill,
    SkillLibrary,
    SkillSegment,
)
from demoskill.library.stats import SkillStats, lagged_regressors, var_sufficient_stats
from demoskill.library.store import SCHEMA_VERSION, load_library, save_library, update_library

__all__ = [
    "SCHEMA_VERSION",
    "KnownFeatureStats",
    "LibrarySkill",
    "SkillLibrary",
    "SkillSegment",
    "SkillStats",
    "lagged_regressors",
    "load_library",
    "save_library",
    "update_library",
    "var_sufficient_stats",
]
