"""A progress bar of runs done / total with an ETA, on stderr (rich), for the CLI and the library."""

from __future__ import annotations

import sys


def bar(quiet: bool = False):
    """A rich progress bar (runs done / total, ETA) on stderr; a no-op when quiet or not a terminal."""
    if quiet or not sys.stderr.isatty():
        return None, lambda: None
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    bar = Progress(
        TextColumn("runs"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("ETA"),
        TimeRemainingColumn(), console=Console(stderr=True),
    )
    task = bar.add_task("runs", total=None)
    state = {"started": False}

    def update(done: int, total: int) -> None:
        if not state["started"]:
            bar.start()
            state["started"] = True
        bar.update(task, completed=done, total=total)

    def stop() -> None:
        if state["started"]:
            bar.stop()
            state["started"] = False

    return update, stop
