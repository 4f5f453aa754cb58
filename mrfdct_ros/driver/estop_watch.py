"""When does the driver know the state of its latched e-stop input? Plain logic, no ROS.

A latched (transient-local) emergency_stop publisher delivers its state only after discovery
has matched it with the driver's reader, and the sample itself follows the match. A driver that
commanded before then could drive the coils with the e-stop on. So:

* start-up lasts hold_s, and beyond it while a matched latched publisher has not delivered
  its state; a latched sample (with every matched publisher delivered) or an asserted e-stop
  ends it early. Meanwhile the driver measures and commands nothing.
* afterwards, a matched latched publisher whose state has not arrived counts as an asserted
  e-stop (status bit, commands refused) until it does.
* a matched publisher that sends nothing for max_wait_s (one that publishes only on a press)
  is no longer waited for.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ['LatchedEstopWatch']


@dataclass
class LatchedEstopWatch:
    """State of the wait; every method takes the time in seconds (a monotonic clock)."""

    started_s: float
    hold_s: float = 1.0
    max_wait_s: float = 5.0

    def __post_init__(self):
        """Start in the start-up wait, unless hold_s is 0."""
        self.starting = self.hold_s > 0.0
        self.matched = 0          # latched publishers matched with the reader
        self.heard = 0            # latched samples received
        self.missing_since_s: float | None = None
        self.gave_up = 0          # waits for a silent publisher abandoned after max_wait_s

    def publisher_matched(self, now_s: float, count: int) -> str | None:
        """The reader's matched-publisher count changed; returns what to log, if anything."""
        self.matched = count
        return self.update(now_s)

    def sample(self, now_s: float) -> str | None:
        """A latched sample arrived (asserted or released)."""
        self.heard += 1
        return self.update(now_s)

    def asserted(self) -> str | None:
        """An asserted e-stop from any publisher: the driver is latched, its state known."""
        if self.starting:
            self.starting = False
            return 'an emergency stop was heard'
        return None

    @property
    def awaiting(self) -> bool:
        """A matched latched publisher's state has not arrived (and is still waited for)."""
        return self.missing_since_s is not None

    @property
    def holding(self) -> bool:
        """The driver must not command: start-up, or a latched state still on its way."""
        return self.starting or self.awaiting

    def update(self, now_s: float) -> str | None:
        """Advance the wait to now_s; returns what to log when it ended, if anything."""
        event = None
        if self.matched > self.heard:
            if self.missing_since_s is None:
                self.missing_since_s = now_s
            elif now_s - self.missing_since_s >= self.max_wait_s:
                # counted as heard: waiting on would hold the bench for good
                self.heard, self.missing_since_s = self.matched, None
                self.gave_up += 1
                event = (f'a latched emergency_stop publisher sent no state in '
                         f'{self.max_wait_s} s: no longer waited for')
        else:
            self.missing_since_s = None
        if self.starting and not self.awaiting:
            if self.heard:
                self.starting = False
                return event or 'a latched emergency_stop was heard'
            if now_s - self.started_s >= self.hold_s:
                self.starting = False
                return event or (f'no latched emergency_stop within estop_startup_hold_s '
                                 f'({self.hold_s} s)')
        return event
