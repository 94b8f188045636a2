"""The simulated tasks by name, and the task a perceived scene belongs to."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from demoskill.exceptions import SimulationError

if TYPE_CHECKING:  # the tasks need the sim extra; their names do not
    from demoskill.demo import Scene
    from demoskill.sim.task import SimTask

#: Task name -> (module, class) of its :class:`~demoskill.sim.task.SimTask`.
TASKS: dict[str, tuple[str, str]] = {
    "pick-place": ("demoskill.sim.pickplace", "PickPlace"),
    "stack": ("demoskill.sim.stack", "Stack"),
    "whiteboard": ("demoskill.sim.whiteboard", "Whiteboard"),
}


def get_task(task: str | SimTask) -> SimTask:
    """The task named ``task`` (a :class:`SimTask` is returned as is)."""
    if not isinstance(task, str):
        return task
    if task not in TASKS:
        raise SimulationError(f"unknown task {task!r}; expected one of {', '.join(TASKS)}")
    module, name = TASKS[task]
    return getattr(importlib.import_module(module), name)()


def task_for_scene(scene: Scene) -> SimTask:
    """The task whose perceived objects are exactly the objects of ``scene``."""
    names = set(scene.names)
    for name in TASKS:
        task = get_task(name)
        if set(task.perceived) == names:
            return task
    known = "; ".join(f"{n}: {', '.join(get_task(n).perceived)}" for n in TASKS)
    raise SimulationError(
        f"no simulated task has the objects {', '.join(sorted(names)) or '(none)'} ({known})"
    )
