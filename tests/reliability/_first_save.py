"""Child process of test_kill_first_save.py: add a saved task to a new library, stopping at
one step of the save to be killed there.

Usage: python _first_save.py TASK_DIR LIBRARY_DIR STEP
Prints "at STEP" when the save reaches STEP (a step of demoskill.library.store's save hook:
"array", "arrays", "manifest"), then sleeps until killed.
"""

from __future__ import annotations

import sys
import time

from demoskill.library import SkillLibrary, store
from demoskill.task import Task


def main() -> None:
    task_dir, library_dir, stop_at = sys.argv[1:4]
    task = Task.load(task_dir)

    def hook(step: str) -> None:
        if step == stop_at:
            print(f"at {step}", flush=True)
            time.sleep(600)

    store._SAVE_HOOK = hook
    SkillLibrary.open(library_dir).add(task)
    print("saved", flush=True)


if __name__ == "__main__":
    main()
