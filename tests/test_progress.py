"""Progress output: a live bar on a terminal, one summary line per stage
anywhere else (CI logs), nothing when disabled."""

from __future__ import annotations

import io

from contextnet3d.progress import is_interactive, progress_bar


class TerminalStream(io.StringIO):
    """A stream that says it is a terminal, as a console's stderr does."""

    def isatty(self) -> bool:
        return True


def test_off_a_terminal_a_stage_prints_one_line_with_its_count_and_no_bar() -> None:
    log = io.StringIO()
    seen = list(progress_bar(range(5), desc="split", unit="room", stream=log))
    assert seen == [0, 1, 2, 3, 4]
    lines = log.getvalue().splitlines()
    assert len(lines) == 1, log.getvalue()
    assert lines[0].startswith("split: 5/5 rooms in ") and lines[0].endswith(" s")
    assert "\r" not in log.getvalue() and "%" not in log.getvalue()


def test_off_a_terminal_an_updated_stage_counts_what_was_done_when_it_closes() -> None:
    log = io.StringIO()
    with progress_bar(total=7, desc="shapenet-part", unit="shape", stream=log) as bar:
        bar.update(3)
        bar.set_postfix_str("chunk 1")
        assert log.getvalue() == ""  # nothing until the stage ends
    bar.close()  # a second close prints nothing more
    assert log.getvalue().splitlines()[0].startswith("shapenet-part: 3/7 shapes in ")
    assert len(log.getvalue().splitlines()) == 1


def test_off_a_terminal_a_stage_without_summary_prints_nothing() -> None:
    log = io.StringIO()
    for _ in progress_bar(range(3), desc="epoch 1/2", unit="step", summary=False, stream=log):
        pass
    assert log.getvalue() == ""


def test_a_disabled_bar_prints_nothing_even_on_a_terminal() -> None:
    terminal = TerminalStream()
    assert list(progress_bar(range(3), desc="evaluate", unit="batch", enabled=False, stream=terminal)) == [0, 1, 2]
    assert terminal.getvalue() == ""


def test_on_a_terminal_the_bar_redraws_in_place() -> None:
    terminal = TerminalStream()
    for _ in progress_bar(range(4), desc="split", unit="room", stream=terminal):
        pass
    text = terminal.getvalue()
    assert "\r" in text and "4/4" in text and "split" in text


def test_a_closed_or_plain_stream_is_not_a_terminal() -> None:
    closed = io.StringIO()
    closed.close()
    assert not is_interactive(closed)
    assert not is_interactive(io.StringIO())
    assert is_interactive(TerminalStream())
