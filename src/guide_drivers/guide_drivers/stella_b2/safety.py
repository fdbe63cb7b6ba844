"""The wheel driver's safety gate: what a command may do to a base carrying a blind person.

Pure logic, no I/O: the driver asks the gate what to send, and the gate answers
with wheel speeds (clamped) or a stop and the reason for it.
"""

from dataclasses import dataclass
import math

from guide_common import paper
from guide_drivers import limits


@dataclass(frozen=True)
class SafetyLimits:
    max_wheel_radps: float = limits.MAX_WHEEL_RADPS
    """Commands above this (rad/s at the wheel) are clamped to it."""
    reject_wheel_radps: float = 2.0 * limits.MAX_WHEEL_RADPS
    """Commands above this are out of range: refused, and the base stops."""
    command_timeout_s: float = 2.0 * paper.STEP_S
    """The watchdog stops the base when no command arrived for this long."""
    stop_threshold: float = paper.STOP_THRESHOLD
    """stop_degree above this stops the base."""


@dataclass(frozen=True)
class Decision:
    """What to do with the base now."""

    move: bool
    left_radps: float = 0.0
    right_radps: float = 0.0
    reason: str = ''
    """Why the base stops or why the command changed; empty when it passed as is."""
    refused: bool = False
    """True when a command was refused (a fault of the sender, logged as an error)."""
    clamped: bool = False


STOPPED = Decision(move=False)


class CommandGate:
    """Validates wheel commands, clamps them, and runs the command watchdog.

    After any stop the gate holds the base stopped until a fresh command arrives;
    after a block (a base fault, a lost link) it refuses every command until
    unblocked, so motion never resumes on its own.
    """

    def __init__(self, limits: SafetyLimits = SafetyLimits()):
        self.limits = limits
        self._target = STOPPED
        self._last_command_s = None
        self._blocked_reason = ''

    @property
    def target(self) -> Decision:
        return self._target

    @property
    def blocked_reason(self) -> str:
        return self._blocked_reason

    def command_age_s(self, now_s: float) -> float:
        return math.inf if self._last_command_s is None else now_s - self._last_command_s

    def on_command(self, left_radps: float, right_radps: float, stop_degree: float,
                   now_s: float) -> Decision:
        """Judge one wheel command received at now_s (monotonic seconds)."""
        self._last_command_s = now_s
        self._target = self._judge(left_radps, right_radps, stop_degree)
        return self._target

    def _judge(self, left, right, stop_degree) -> Decision:
        lim = self.limits
        values = (left, right, stop_degree)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in values):
            return Decision(False, reason=f'refused non-finite command (left={left}, '
                            f'right={right}, stop_degree={stop_degree})', refused=True)
        if not 0.0 <= stop_degree <= 1.0:
            return Decision(False, reason=f'refused stop_degree {stop_degree} outside [0, 1]',
                            refused=True)
        if max(abs(left), abs(right)) > lim.reject_wheel_radps:
            return Decision(False, reason=f'refused out-of-range command (left={left:.3f}, '
                            f'right={right:.3f} rad/s; limit {lim.reject_wheel_radps} rad/s)',
                            refused=True)
        if self._blocked_reason:
            return Decision(False, reason=f'refused command: {self._blocked_reason}',
                            refused=True)
        if stop_degree > lim.stop_threshold:
            return Decision(False, reason=f'stop requested (stop_degree {stop_degree:.2f})')
        cap = lim.max_wheel_radps
        cl, cr = max(-cap, min(cap, left)), max(-cap, min(cap, right))
        if (cl, cr) != (left, right):
            return Decision(True, cl, cr, clamped=True,
                            reason=f'clamped ({left:.3f}, {right:.3f}) to ({cl:.3f}, {cr:.3f})'
                            f' rad/s')
        return Decision(True, left, right)

    def tick(self, now_s: float) -> Decision:
        """Run the watchdog; return the decision for now."""
        if self._target.move and self.command_age_s(now_s) > self.limits.command_timeout_s:
            self._target = Decision(False, reason=f'watchdog: no command for '
                                    f'{self.command_age_s(now_s):.2f} s '
                                    f'(limit {self.limits.command_timeout_s:.2f} s)')
        return self._target

    def stop(self, reason: str) -> Decision:
        """Stop now; a fresh command may move the base again."""
        self._target = Decision(False, reason=reason)
        return self._target

    def block(self, reason: str) -> Decision:
        """Stop and refuse every command until unblock()."""
        self._blocked_reason = reason
        return self.stop(reason)

    def unblock(self):
        """Allow commands again; the base stays stopped until a fresh one arrives."""
        self._blocked_reason = ''
