"""The progress line and the notices of cabctl.core.progress, on a fake terminal."""

from __future__ import annotations

import io

import pytest

from cabctl.core import progress as progress_module
from cabctl.core.errors import ParameterError
from cabctl.core.progress import (
    Progress,
    ProgressParts,
    enable_notices,
    notice,
    notices_enabled,
    progress_for,
)


class Terminal(io.StringIO):
    """A stream that says it is a terminal."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def clock(monkeypatch):
    """A settable ``time.perf_counter`` of the module [s]."""
    now = [100.0]
    monkeypatch.setattr(progress_module.time, "perf_counter", lambda: now[0])
    return now


def test_progress_draws_counts_rate_time_left_and_ends_the_line(clock):
    stream = Terminal()
    bar = Progress(10, stream, unit="points", label="chart")
    clock[0] += 2.0
    bar.advance(4)  # 4 points in 2 s: 2/s, 6 left: 3 s
    text = stream.getvalue()
    assert text.startswith("\rchart: [") and "4/10 points, 2.0/s, 00:03 left" in text
    assert not text.endswith("\n")
    clock[0] += 0.05
    bar.advance(1)  # within REDRAW_S: not redrawn
    assert stream.getvalue() == text
    clock[0] += 2.95
    bar.advance(5)
    text = stream.getvalue()
    assert "10/10 points, 2.0/s, 00:00 left" in text and text.endswith("\n")
    assert "#" * progress_module.BAR_WIDTH in text
    bar.advance(1)  # done: nothing more
    assert stream.getvalue() == text


def test_progress_draws_nothing_on_a_stream_that_is_not_a_terminal():
    stream = io.StringIO()
    with Progress(3, stream) as bar:
        bar.advance(1)
        bar.advance(2)
    assert stream.getvalue() == ""
    forced = io.StringIO()
    Progress(1, forced, force=True).advance(1)
    assert "1/1 points" in forced.getvalue()


def test_progress_ended_early_clears_its_line(clock):
    stream = Terminal()
    with pytest.raises(RuntimeError):
        with Progress(10, stream) as bar:
            bar.advance(3)
            raise RuntimeError("failed")
    text = stream.getvalue()
    drawn = text.split("\r")[1]
    assert "3/10" in drawn
    assert text.endswith("\r" + " " * len(drawn) + "\r")  # blanked, the cursor at column 0


def test_clear_all_and_notice_clear_a_partly_drawn_line(clock):
    stream = Terminal()
    bar = Progress(10, stream)
    bar.advance(2)
    previous = enable_notices(True)
    try:
        assert notices_enabled()
        notice("compiling", stream)
    finally:
        enable_notices(previous)
    assert stream.getvalue().endswith(" \rcompiling\n")
    clock[0] += 1.0
    bar.advance(1)  # drawn again after the notice
    assert stream.getvalue().rstrip(" ").endswith("left")
    Progress.clear_all()
    assert stream.getvalue().endswith("\r")


def test_notice_is_quiet_unless_enabled_and_on_a_terminal():
    stream, plain = Terminal(), io.StringIO()
    previous = enable_notices(False)
    try:
        notice("compiling", stream)
        assert stream.getvalue() == ""
        enable_notices(True)
        notice("compiling", plain)
        assert plain.getvalue() == ""
    finally:
        enable_notices(previous)


def test_progress_for_accepts_false_true_a_callback_or_a_progress(monkeypatch):
    calls = []
    with progress_for(lambda done, total: calls.append((done, total)), 4) as r:
        r.advance(2)
        r.update(3, 6)  # a revised total
        r.advance(4)  # past the estimate: the total stays ahead until finish
        r.finish()
    assert calls == [(2, 4), (3, 6), (7, 8), (7, 7)]
    quiet = progress_for(False, 3)
    quiet.advance(3)  # nothing to call
    stream = Terminal()
    monkeypatch.setattr(progress_module.sys, "stderr", stream)
    with progress_for(True, 2, unit="laws", label="case") as r:
        r.advance(2)
    assert "case: [" in stream.getvalue() and "2/2 laws" in stream.getvalue()
    mine = Progress(2, Terminal())
    progress_for(mine, 2).advance(2)
    assert mine.done == 2 and mine.finished
    with pytest.raises(ParameterError, match="progress = 3: expected True, False"):
        progress_for(3, 1)


def test_progress_line_fits_the_terminal_width():
    bar = Progress(100, io.StringIO(), label="frequency response", unit="% of the span")
    bar.done = 40
    wide, narrow = bar.line(), bar.line(60)
    assert f"[{'#' * 12}{'.' * 18}]" in wide
    assert len(narrow) <= 59 and "[" in narrow  # the bar shortened, then the text cut
    assert bar.line(80).endswith("left") and len(bar.line(80)) <= 79


def test_progress_parts_report_the_sum_of_every_part_from_any_thread():
    """Each part's last (done, total) counts; the sum goes to the reporter, once per
    change; parts reported from many threads at once lose nothing."""
    import threading

    calls = []
    bar = progress_for(lambda done, total: calls.append((done, total)), 300)
    parts = ProgressParts(bar, 3, 100)
    parts.part(1)(40, 100)
    parts.part(0)(10, 100)
    parts.part(1)(100, 200)  # a part found more to do
    assert calls == [(40, 300), (50, 300), (110, 400)]
    many = ProgressParts(progress_for(None, 0), 8, 1000)

    def count(i):
        for done in range(1, 1001):
            many.part(i)(done, 1000)

    threads = [threading.Thread(target=count, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert many.reporter.done == 8000 and many.reporter.total == 8000
