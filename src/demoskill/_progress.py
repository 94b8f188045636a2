"""Progress of long work: a bar on a terminal, dated lines in a log, a callback, or nothing.

``progress`` arguments across the package take one of:

- ``False`` / ``None``: silent;
- ``True``: a tqdm bar on standard error when it is a terminal, otherwise one line on standard
  error at most every :data:`LINE_INTERVAL_S` seconds (and at the end), so a log file shows
  that a run of many minutes is alive: ``BP-AR-HMM sweeps: 4200/10000 (42 %), 3 of 10 chains
  done, 61 s elapsed, 69 sweeps/s``;
- a callable ``progress(done, total)``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

ProgressLike = bool | Callable[[int, int], None] | None

#: Seconds between two progress lines when standard error is not a terminal.
LINE_INTERVAL_S = 10.0


class Progress:
    """Counts ``done`` out of ``total`` and shows it as ``progress`` asks (see the module).

    Parameters
    ----------
    progress : bool, callable or None
    total : int
    desc : str
        What is counted, e.g. ``"BP-AR-HMM sweeps"``.
    unit : str
        The tqdm unit.
    stream : file, optional
        Default standard error.
    clock : callable, optional
        Seconds (``time.monotonic``); replaceable in tests.
    """

    def __init__(
        self,
        progress: ProgressLike,
        total: int,
        desc: str,
        unit: str = "it",
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.total = int(total)
        self.desc = desc
        self.done = 0
        self.detail = ""
        self._callback = progress if callable(progress) else None
        self._stream = stream if stream is not None else sys.stderr
        self._clock = clock
        self._start = clock()
        self._last_line = self._start
        self._bar: Any = None
        self._lines = False
        if progress is True:
            if _is_terminal(self._stream):
                from tqdm.auto import tqdm

                self._bar = tqdm(total=self.total, desc=desc, unit=unit, file=self._stream)
            else:
                self._lines = True

    def update(self, done: int, detail: str = "") -> None:
        """Set the count to ``done`` (monotone); ``detail`` is shown after the count."""
        done = min(int(done), self.total)
        step = done - self.done
        self.done = max(done, self.done)
        self.detail = detail
        if self._bar is not None:
            if step > 0:
                self._bar.update(step)
            if detail:
                self._bar.set_postfix_str(detail, refresh=False)
        if self._callback is not None:
            self._callback(self.done, self.total)
        if self._lines and self._clock() - self._last_line >= LINE_INTERVAL_S:
            self._write_line()

    def close(self) -> None:
        """End the bar, or write the final line."""
        if self._bar is not None:
            self._bar.close()
        elif self._lines:
            self._write_line()
            self._lines = False

    def line(self) -> str:
        """The text of a progress line now."""
        elapsed = self._clock() - self._start
        share = 100.0 * self.done / self.total if self.total else 100.0
        text = f"{self.desc}: {self.done}/{self.total} ({share:.0f} %)"
        if self.detail:
            text += f", {self.detail}"
        text += f", {elapsed:.0f} s elapsed"
        if elapsed > 0 and self.done:
            text += f", {self.done / elapsed:.3g}/s"
        return text

    def _write_line(self) -> None:
        self._last_line = self._clock()
        try:
            print(self.line(), file=self._stream, flush=True)
        except (OSError, ValueError):  # a closed or broken log must not stop the work
            self._lines = False

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_terminal(stream: TextIO) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False
