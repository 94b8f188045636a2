"""Child process of test_kill.py: grow and save a library in a loop until killed.

Usage: python _save_loop.py DIR FIRST MODE [STEP]
  MODE "phase": print "at STEP" when save_library reaches STEP, then sleep (to be killed there).
  MODE "slow":  sleep a few random milliseconds at every step of every save.
Prints "saving K" before and "saved K" after saving the library with tasks t0..tK.
"""

from __future__ import annotations

import random
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from builders import task_named

from demoskill.library import SkillLibrary, store


def main() -> None:
    path, first, mode = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    stop_at = sys.argv[4] if len(sys.argv) > 4 else None
    chance = random.Random(first)

    def hook(step: str) -> None:
        if mode == "phase" and step == stop_at:
            print(f"at {step}", flush=True)
            time.sleep(600)
        elif mode == "slow":
            time.sleep(chance.uniform(0.0, 0.03))

    store._SAVE_HOOK = hook
    library = SkillLibrary.load(path)
    k = first
    while True:
        demos, seg = task_named(f"t{k}")
        library.add_task(f"t{k}", demos, seg, skill_map={1: 0})
        print(f"saving {k}", flush=True)
        library.save(path)
        print(f"saved {k}", flush=True)
        k += 1


if __name__ == "__main__":
    main()
