"""A persistent, growing skill library (Niekum et al. 2012, section V-B).

:class:`SkillLibrary` keeps every skill's VAR sufficient statistics (in the library's
normalised coordinates), the frames and segments it was seen in, optional DMP weights, and the
tasks (demonstrations, segmentation, frames) it came from. :meth:`SkillLibrary.save` writes a
directory (``manifest.json`` + NPZ arrays) atomically; :meth:`SkillLibrary.load` checks it.
The format is described in ``docs/library.md``.
"""

from demoskill.library.model import (
    KnownFeatureStats,
    LibrarySkill,
    SkillLibrary,
    SkillSegment,
    Task,
)
from demoskill.library.stats import SkillStats, lagged_regressors, var_sufficient_stats
from demoskill.library.store import SCHEMA_VERSION, load_library, save_library

__all__ = [
    "SCHEMA_VERSION",
    "KnownFeatureStats",
    "LibrarySkill",
    "SkillLibrary",
    "SkillSegment",
    "SkillStats",
    "Task",
    "lagged_regressors",
    "load_library",
    "save_library",
    "var_sufficient_stats",
]
