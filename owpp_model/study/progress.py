"""A plain-text progress bar for the console (no dependency)."""

from __future__ import annotations

import sys
import time
from typing import TextIO

__all__ = ["TextProgress"]


class TextProgress:
    """``[#####-----]  12/40 chunks  30 %  12 s, about 28 s left`` on one line, redrawn in place.

    On a stream that is not a terminal a line is printed at every tenth of the
    work instead of redrawing.
    """

    def __init__(self, total: int, done: int = 0, stream: TextIO | None = None, width: int = 30,
                 label: str = "atlas") -> None:
        self.total, self.done, self.width, self.label = max(int(total), 1), int(done), width, label
        self.stream = stream if stream is not None else sys.stderr
        self.start = time.monotonic()
        self.first = self.done
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_decile = -1
        self.draw()

    def line(self) -> str:
        """The bar as text."""
        frac = self.done / self.total
        fill = int(round(frac * self.width))
        el = time.monotonic() - self.start
        made = self.done - self.first
        left = f", about {el / made * (self.total - self.done):.0f} s left" if made and frac < 1 else ""
        return (f"{self.label} [{'#' * fill}{'-' * (self.width - fill)}] {self.done}/{self.total} chunks "
                f"{100 * frac:3.0f} %  {el:.0f} s{left}")

    def draw(self) -> None:
        if self.tty:
            self.stream.write("\r" + self.line())
        else:
            decile = int(10 * self.done / self.total)
            if decile == self._last_decile:
                return
            self._last_decile = decile
            self.stream.write(self.line() + "\n")
        self.stream.flush()

    def update(self, n: int = 1) -> None:
        """``n`` more chunks are done."""
        self.done += n
        self.draw()

    def close(self) -> None:
        """End the line."""
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
