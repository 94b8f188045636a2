"""Child process of test_writers.py: ``demoskill learn`` into one library per trial, in step
with the other writers.

Usage: python _writer.py ID N_WRITERS INPUT TRIALS_DIR N_TRIALS

For every trial k the writer announces itself (``TRIALS_DIR/k/ready-ID``), waits until all
``N_WRITERS`` have, then runs ``demoskill learn INPUT --library TRIALS_DIR/k/lib --task wID``
through :func:`demoskill.cli.main` (the sampler's run is the window in which another writer
saves) and prints ``trial k status S from T0 to T1`` (wall-clock seconds of the run).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from demoskill.cli import main


def wait_for_all(folder: Path, ident: str, n_writers: int) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"ready-{ident}").touch()
    deadline = time.monotonic() + 300
    while len(list(folder.glob("ready-*"))) < n_writers:
        if time.monotonic() > deadline:
            raise SystemExit(f"writer {ident}: the others never came to {folder}")
        time.sleep(0.002)


def run() -> None:
    ident, n_writers, source, trials, n_trials = sys.argv[1:6]
    for k in range(int(n_trials)):
        folder = Path(trials) / str(k)
        wait_for_all(folder, ident, int(n_writers))
        argv = ["learn", source, "--library", str(folder / "lib"), "--task", f"w{ident}"]
        argv += ["--chains", "1", "--iters", "3", "--jobs", "1", "--quiet"]
        start = time.time()
        status = main(argv)
        print(f"trial {k} status {status} from {start:.3f} to {time.time():.3f}", flush=True)


if __name__ == "__main__":
    run()
