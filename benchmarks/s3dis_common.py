"""Shared pieces of the S3DIS benchmarks: single-run timing, and the origin of
their synthetic rooms (``contextnet3d.synthetic.write_uniform_room``)."""

from __future__ import annotations

from collections.abc import Callable

from _timing import best_time


def best_of(repeats: int, work: Callable[[], object]) -> float:
    """The fastest of `repeats` single runs, in seconds (the least disturbed by
    the other users of a shared machine); for calls long enough to time alone."""
    return best_time(work, repeat=repeats, min_seconds=0.0, warm_up=False)


#: Where the benchmarks' rooms start: away from zero, as S3DIS rooms are.
ROOM_ORIGIN = (-20.5, 36.8, 0.07)
