"""The errors demoskill raises for bad input and misuse.

Every error a user can cause derives from :class:`DemoskillError`; the command line prints it as
one line and exits non-zero. Anything else escaping is a bug.
"""

from __future__ import annotations


class DemoskillError(Exception):
    """Base class of every error caused by input or usage rather than by a bug."""


class DemoFormatError(DemoskillError, ValueError):
    """A recording could not be read: names the file and the row or field."""


class InvalidDemonstrationError(DemoskillError, ValueError):
    """A :class:`~demoskill.demo.Demonstration` or :class:`~demoskill.demo.Scene` is invalid."""


class NotFittedError(DemoskillError, RuntimeError):
    """An estimator was queried before ``fit``."""


class SegmentationError(DemoskillError, ValueError):
    """A segmentation is inconsistent with the demonstrations it is used with."""


class LibraryError(DemoskillError):
    """A skill library on disk is missing, corrupted or of an unknown schema version."""


class ReplayError(DemoskillError):
    """A task cannot be replayed in the given scene (no usable demonstration, missing object)."""


class KinematicsError(DemoskillError):
    """Inverse kinematics failed: a pose is unreachable or violates joint limits."""


class SimulationError(DemoskillError):
    """The simulator is unavailable or a simulated run went wrong."""


class DMPError(DemoskillError, ValueError):
    """A DMP's settings or the arguments of a plan are invalid (names the setting and value)."""


class ClusterError(DemoskillError, RuntimeError):
    """A dask cluster cannot be used: ``distributed`` not installed, the scheduler unreachable,
    no workers, or workers without the same demoskill version."""


class OutputError(DemoskillError, OSError):
    """An output file cannot be written (folder missing or read-only, a folder in the way, an
    unknown figure format); names the file. Also an :class:`OSError`, as before."""
