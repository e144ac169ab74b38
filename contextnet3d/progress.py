"""Progress reporting shared by every command: a live tqdm bar on a terminal,
and on anything else (a CI log, a file, a pipe) no bar but at most one line
per stage when it ends, so logs stay readable.

tqdm alone would either draw its carriage-return updates into the log or,
with ``disable=None``, say nothing at all; neither tells a reader of a CI log
what ran and how long it took.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from typing import IO, Any, TypeVar

from tqdm import tqdm as text_tqdm
from tqdm.auto import tqdm as auto_tqdm

T = TypeVar("T")


def is_interactive(stream: IO[str]) -> bool:
    """Whether ``stream`` is a terminal (or a Jupyter cell) a bar can redraw in.

    Args:
        stream: where the bar would be drawn.
    """
    if "ipykernel" in sys.modules and stream in (sys.stderr, sys.stdout):
        # A notebook's streams are not TTYs, yet tqdm.auto draws a widget there.
        return True
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


class _NullStream:
    """Where a bar that must not draw sends its output."""

    def write(self, text: str) -> int:
        return len(text)

    def flush(self) -> None:
        pass


class StageLine(text_tqdm):  # type: ignore[misc]
    """A bar that draws nothing and prints one summary line when it closes:
    ``<desc>: <n>/<total> <units> in <seconds> s``. It counts like tqdm, so
    call sites use ``update``, ``set_postfix`` and iteration unchanged."""

    def __init__(self, *args: Any, line_stream: IO[str], **kwargs: Any) -> None:
        self._line_stream = line_stream
        self._line_started = time.perf_counter()
        super().__init__(*args, file=_NullStream(), **kwargs)

    def close(self) -> None:
        if self.disable:  # already closed (tqdm disables a bar as it closes it)
            return
        done, total = self.n, self.total
        super().close()
        counted = f"{done}/{total}" if total is not None else f"{done}"
        seconds = time.perf_counter() - self._line_started
        label = f"{self.desc}: " if self.desc else ""
        print(f"{label}{counted} {_plural(self.unit, total or done)} in {seconds:.1f} s", file=self._line_stream, flush=True)


def _plural(unit: str, count: int) -> str:
    if count == 1:
        return unit
    return unit + ("es" if unit.endswith(("s", "sh", "ch", "x")) else "s")


def progress_bar(
    iterable: Iterable[T] | None = None,
    *,
    desc: str,
    unit: str,
    total: int | None = None,
    enabled: bool = True,
    summary: bool = True,
    stream: IO[str] | None = None,
    **tqdm_options: Any,
) -> text_tqdm:
    """The progress bar every contextnet3d command uses.

    Args:
        iterable: what to iterate over, as for tqdm (None: call ``update``).
        desc: the stage's name, shown on the bar and in the summary line.
        unit: what one step counts (``room``, ``shape``, ``step``).
        total: the number of steps when ``iterable`` has no length.
        enabled: False draws and prints nothing (a ``--quiet`` run).
        summary: on a stream that is not a terminal, print the one summary
            line when the stage ends (False: print nothing there, for stages
            that already log their own line, such as a training epoch).
        stream: where the bar or line goes (default: stderr).
        **tqdm_options: passed on to tqdm (``leave``, ``initial``, ...).

    Returns:
        A tqdm instance; close it (or use it as a context manager or loop
        over it to the end) so the summary line is printed.
    """
    stream = sys.stderr if stream is None else stream
    if not enabled or (not summary and not is_interactive(stream)):
        return text_tqdm(iterable, desc=desc, unit=unit, total=total, disable=True, **tqdm_options)
    if is_interactive(stream):
        return auto_tqdm(iterable, desc=desc, unit=unit, total=total, file=stream, **tqdm_options)
    return StageLine(iterable, desc=desc, unit=unit, total=total, line_stream=stream, **tqdm_options)
