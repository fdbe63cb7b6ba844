"""The wheel driver's safety gate: what a command may do to a base carrying a blind person.

Pure logic, no I/O: the driver asks the gate what to send, and the gate answers
with wheel speeds (clamped) or a stop, its cause and the reason for it.
"""

from dataclasses import dataclass
import math

from guide_common.command import CommandLimits, CommandRefused, Refusal, judge_command
from guide_drivers.stella_b2.causes import Cause

REFUSAL_CAUSES = {Refusal.NON_FINITE: Cause.NON_FINITE,
                  Refusal.BAD_STOP_DEGREE: Cause.BAD_STOP_DEGREE,
                  Refusal.OUT_OF_RANGE: Cause.OUT_OF_RANGE,
                  Refusal.STALE: Cause.STALE_COMMAND}
"""The driver's cause (diagnostic level) for each refusal of the command contract."""


@dataclass(frozen=True)
class Decision:
    """What to do with the base now."""

    move: bool
    left_radps: float = 0.0
    right_radps: float = 0.0
    reason: str = ''
    """Why the base stops or why the command changed; empty when it passed as is."""
    refused: bool = False
    """True when a command was refused (the base stops)."""
    clamped: bool = False
    cause: Cause = Cause.NONE


STOPPED = Decision(move=False)


class CommandGate:
    """Validates wheel commands, clamps them, and runs the command watchdog.

    After any stop the gate holds the base stopped until a fresh command arrives;
    while any block is raised (a base fault, a lost link, a released grip) it
    refuses every command, so motion never resumes on its own.
    """

    def __init__(self, limits: CommandLimits = CommandLimits()):
        self.limits = limits
        self._target = STOPPED
        self._last_command_s = None
        self._blocks = {}
        """group -> (cause, reason) of every raised block, oldest first."""

    @property
    def target(self) -> Decision:
        return self._target

    @property
    def block_cause(self) -> Cause | None:
        """The most severe raised block's cause, None when commands are accepted."""
        if not self._blocks:
            return None
        return max((c for c, _ in self._blocks.values()), key=lambda c: c.level)

    @property
    def blocked_reason(self) -> str:
        cause = self.block_cause
        return '' if cause is None else self._blocks[cause.group][1]

    def blocked(self, group: str) -> Cause | None:
        entry = self._blocks.get(group)
        return None if entry is None else entry[0]

    def command_age_s(self, now_s: float) -> float:
        return math.inf if self._last_command_s is None else now_s - self._last_command_s

    def on_command(self, left_radps: float, right_radps: float, stop_degree: float,
                   now_s: float, stamp_age_s: float | None = None) -> Decision:
        """Judge one wheel command received at now_s (monotonic s), stamped stamp_age_s ago."""
        self._last_command_s = now_s
        self._target = self._judge(left_radps, right_radps, stop_degree, stamp_age_s)
        return self._target

    def _judge(self, left, right, stop_degree, stamp_age_s) -> Decision:
        try:
            verdict = judge_command(left, right, stop_degree, self.limits, stamp_age_s)
        except CommandRefused as refusal:
            return Decision(False, reason=f'refused {refusal}', refused=True,
                            cause=REFUSAL_CAUSES[refusal.refusal])
        cause = self.block_cause
        if cause is not None:
            return Decision(False, reason=f'refused command: {self.blocked_reason}',
                            refused=True, cause=cause)
        if verdict.stop:
            return Decision(False, reason=f'stop requested (stop_degree {stop_degree:.2f})',
                            cause=Cause.STOP_REQUESTED)
        if verdict.clamped:
            cl, cr = verdict.left_radps, verdict.right_radps
            return Decision(True, cl, cr, clamped=True, cause=Cause.CLAMPED,
                            reason=f'clamped ({left:.3f}, {right:.3f}) to ({cl:.3f}, {cr:.3f})'
                            f' rad/s')
        return Decision(True, left, right)

    def tick(self, now_s: float) -> Decision:
        """Run the watchdog; return the decision for now."""
        if self._target.move and self.command_age_s(now_s) > self.limits.command_timeout_s:
            self._target = Decision(False, cause=Cause.WATCHDOG, reason=f'watchdog: no command '
                                    f'for {self.command_age_s(now_s):.2f} s '
                                    f'(limit {self.limits.command_timeout_s:.2f} s)')
        return self._target

    def stop(self, cause: Cause, reason: str) -> Decision:
        """Stop now; a fresh command may move the base again."""
        self._target = Decision(False, reason=reason, cause=cause)
        return self._target

    def block(self, cause: Cause, reason: str) -> Decision:
        """Stop and refuse every command until unblock(cause.group)."""
        assert cause.group, f'{cause} does not block'
        self._blocks[cause.group] = (cause, reason)
        return self.stop(cause, reason)

    def unblock(self, group: str) -> bool:
        """Lift one group's block; True if that left no block (the base stays stopped)."""
        self._blocks.pop(group, None)
        return not self._blocks
