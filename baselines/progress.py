"""The scripts' one progress display: a rich bar in a terminal, plain lines elsewhere.

Under a pipe, in a log file or in CI, rich draws nothing (a bar needs a terminal), so a long
run would print nothing until it ends.  :func:`progress` then prints a plain line at the start,
at every tenth of the total and at the end::

    MI-gradient trial: 20/200 steps (10%), 4.1 s, OSPA 6.12 m  H 5.03  cells 22

Every script uses it (no tqdm), so every command behaves the same under a pipe.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager

from rich.console import Console

__all__ = ["Tracker", "progress"]


class Tracker:
    """What :func:`progress` yields: ``advance(n, status=...)``."""

    def __init__(self, description: str, total: int, unit: str, console: Console,
                 bar=None, task=None) -> None:
        self.description = description
        self.total = max(int(total), 0)
        self.unit = unit
        self.console = console
        self.done = 0
        self.status = ""
        self._bar, self._task = bar, task
        self._t0 = time.perf_counter()
        self._printed_tenth = -1

    def advance(self, n: int = 1, status: str | None = None) -> None:
        self.done += n
        if status is not None:
            self.status = status
        if self._bar is not None:
            self._bar.update(self._task, advance=n, s=self.status)
            return
        tenth = 10 if self.total == 0 else min(10, 10 * self.done // self.total)
        if tenth > self._printed_tenth:
            self._printed_tenth = tenth
            self.line()

    def line(self) -> None:
        """Print the plain progress line now."""
        pct = f" ({100 * self.done // self.total}%)" if self.total else ""
        text = (f"{self.description}: {self.done}/{self.total} {self.unit}{pct}, "
                f"{time.perf_counter() - self._t0:.1f} s")
        if self.status:
            text += f", {self.status}"
        self.console.print(text, markup=False, highlight=False, soft_wrap=True)


@contextmanager
def progress(description: str, total: int, unit: str = "", console: Console | None = None,
             transient: bool = False) -> Iterator[Tracker]:
    """A progress display for ``total`` units of work: a rich bar when ``console`` writes to a
    terminal, else plain lines (see the module docstring); ``transient`` removes the bar at
    the end (the plain lines stay)."""
    console = console or Console()
    if not console.is_terminal:
        tracker = Tracker(description, total, unit, console)
        tracker.line()
        tracker._printed_tenth = 0
        yield tracker
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [TextColumn(f"[bold]{description}"), BarColumn(), MofNCompleteColumn(),
               TextColumn(unit), TextColumn("{task.fields[s]}"), TimeElapsedColumn(),
               TimeRemainingColumn()]
    with Progress(*columns, console=console, transient=transient) as bar:
        task = bar.add_task(description, total=total, s="")
        yield Tracker(description, total, unit, console, bar, task)
