"""Progress lines for runs without a terminal."""

from __future__ import annotations

import logging

import pytest

from graspaff.progress import ProgressLog


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_lines_come_at_most_every_interval_and_at_the_end(
    caplog: pytest.LogCaptureFixture,
) -> None:
    clock = Clock()
    log = ProgressLog("trials", 10, done=2, every_s=30.0, clock=clock)
    with caplog.at_level(logging.INFO, logger="graspaff.progress"):
        for k in range(8):
            clock.now += 10.0
            log.advance(note=f"t{k}")
    lines = [r.getMessage() for r in caplog.records]
    # at 30 s, 60 s and the last trial (80 s)
    assert len(lines) == 3
    assert lines[0] == "trials 5/10 (0.1 per s, about 50 s left): t2"
    assert lines[-1].startswith("trials 10/10 (0.1 per s, about 0 s left)")


def test_a_terminal_run_logs_nothing(caplog: pytest.LogCaptureFixture) -> None:
    log = ProgressLog("trials", 2, enabled=False)
    with caplog.at_level(logging.INFO, logger="graspaff.progress"):
        log.advance()
        log.advance()
    assert not caplog.records


def test_the_time_left_reads_in_minutes_and_hours() -> None:
    clock = Clock()
    log = ProgressLog("seeds", 1000, clock=clock)
    clock.now = 10.0
    log.done = 1
    assert log.line() == "seeds 1/1000 (0.1 per s, about 2 h 46 min left)"
