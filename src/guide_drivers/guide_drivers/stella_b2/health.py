"""When a B2 link that failed may be trusted again, and when its faults escalate.

One good reply after a fault is not enough: an intermittent link would give
stop-go pulses forever. The link is trusted after `recover_exchanges` good
exchanges in a row; `escalate_faults` fault episodes within `escalate_window_s`
escalate, and an escalated link is trusted only after `quiet_period_s` without
any fault. Pure logic on monotonic seconds.
"""

from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class HealthConfig:
    recover_exchanges: int = 10
    escalate_faults: int = 3
    escalate_window_s: float = 10.0
    quiet_period_s: float = 5.0


class LinkHealth:
    def __init__(self, config: HealthConfig = HealthConfig()):
        self.config = config
        self.good_in_a_row = 0
        self.escalated = False
        self._failing = False
        self._episodes = deque()
        self._last_fault_s = None

    def fault(self, now_s: float) -> bool:
        """Record a failed exchange (or a lost port); return True if the link is escalated."""
        self.good_in_a_row = 0
        self._last_fault_s = now_s
        if not self._failing:
            self._failing = True
            self._episodes.append(now_s)
        while self._episodes and now_s - self._episodes[0] > self.config.escalate_window_s:
            self._episodes.popleft()
        if len(self._episodes) >= self.config.escalate_faults:
            self.escalated = True
        return self.escalated

    def good(self, now_s: float):
        """Record a good exchange."""
        self.good_in_a_row += 1
        self._failing = False
        if self.escalated and now_s - self._last_fault_s >= self.config.quiet_period_s:
            self.escalated = False
            self._episodes.clear()

    def new_link(self):
        """Start a reopened port untrusted; the fault history stays."""
        self.good_in_a_row = 0

    def trusted(self) -> bool:
        return not self.escalated and self.good_in_a_row >= self.config.recover_exchanges
