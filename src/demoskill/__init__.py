"""demoskill: learn and generalise multi-step robot tasks from unstructured demonstrations.

An implementation of Niekum et al. (2012), "Learning and Generalization of Complex Tasks from
Unstructured Demonstrations". One path does it all::

    import demoskill
    demos = demoskill.load_demonstrations("demos/")
    task = demoskill.learn(demos, chains=10, iters=1000, seed=0)
    plan = task.plan(scene)

:func:`learn` is the whole pipeline (:mod:`demoskill.task`): preprocessing decided from the data,
BP-AR-HMM segmentation (:mod:`demoskill.segment`), coordinate-frame detection
(:mod:`demoskill.frames`), one Dynamic Movement Primitive per segment (:mod:`demoskill.dmp`);
:meth:`Task.plan` replays it in a new scene (:mod:`demoskill.replay`). :class:`SkillLibrary`
keeps skills across tasks (:mod:`demoskill.library`); the paper's experiments run in a MuJoCo
simulation (:mod:`demoskill.sim`, :mod:`demoskill.experiments`).

Quaternions are x y z w everywhere; times in seconds; arrays ``(n_steps, n_dims)``.
"""

__version__ = "0.2.0"

from importlib import import_module
from typing import Any

from demoskill.demo import CARTESIAN_CHANNELS, Demonstration, ObjectPose, Scene
from demoskill.exceptions import DemoskillError

#: Imported on first use (PEP 562), so ``import demoskill`` and the command line start fast.
_LAZY = {
    "learn": "demoskill.task",
    "Task": "demoskill.task",
    "Plan": "demoskill.replay",
    "RobotModel": "demoskill.robot.model",
    "SkillLibrary": "demoskill.library",
    "load_demonstrations": "demoskill.io",
}

__all__ = [
    "CARTESIAN_CHANNELS",
    "Demonstration",
    "DemoskillError",
    "ObjectPose",
    "Plan",
    "RobotModel",
    "Scene",
    "SkillLibrary",
    "Task",
    "__version__",
    "learn",
    "load_demonstrations",
]


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'demoskill' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
