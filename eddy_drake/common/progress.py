"""A one-line progress bar with an ETA on a terminal, for computations of a few minutes.

``ProgressLine`` rewrites one line of stderr in place: the stage (mesh, factorise, the k-th of N
steps), a bar over the counted steps, the elapsed time and, once a step is done, the remaining time
(the steps done so far, extrapolated: steps of one computation cost about the same).  It prints
nothing unless the stream is a terminal (or ``enabled`` says so), so logs and pipes stay clean.
"""

from __future__ import annotations

import sys
import time

#: Characters of the bar.
BAR_WIDTH = 24


def _clock(seconds: float) -> str:
    minutes, seconds = divmod(int(round(seconds)), 60)
    return f"{minutes}:{seconds:02d}"


class ProgressLine:
    """One line of progress for ``label`` on ``stream`` (default stderr).

    ``stage(text)`` names a stage of unknown length; ``step(done, total, text)`` counts steps (the
    bar and the ETA); ``finish(text)`` ends the line.  ``enabled`` None: only on a terminal.
    """

    def __init__(self, label: str, *, stream=None, enabled: bool | None = None):
        self.label = label
        self.stream = sys.stderr if stream is None else stream
        if enabled is None:
            isatty = getattr(self.stream, "isatty", None)
            enabled = bool(isatty and isatty())
        self.enabled = enabled
        self.start = time.perf_counter()
        self._steps_start: float | None = None
        self._width = 0

    def _write(self, text: str, end: str = "") -> None:
        if not self.enabled:
            return
        line = f"{self.label}: {text}"
        padding = " " * max(self._width - len(line), 0)
        self._width = len(line)
        self.stream.write(f"\r{line}{padding}{end}")
        self.stream.flush()

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def stage(self, text: str) -> None:
        self._write(f"{text} ({_clock(self.elapsed())})")

    def step(self, done: int, total: int, text: str) -> None:
        now = time.perf_counter()
        if self._steps_start is None or done <= 0:
            self._steps_start = now
        fraction = min(max(done / total, 0.0), 1.0) if total > 0 else 1.0
        filled = int(round(BAR_WIDTH * fraction))
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        eta = ""
        if done > 0 and done < total:
            per_step = (now - self._steps_start) / done
            eta = f", ETA {_clock(per_step * (total - done))}"
        self._write(f"[{bar}] {100 * fraction:3.0f}% {text} ({_clock(self.elapsed())}{eta})")

    def finish(self, text: str) -> None:
        self._write(f"{text} in {_clock(self.elapsed())}", end="\n")
