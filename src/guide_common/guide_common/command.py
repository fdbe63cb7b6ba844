"""The wheel-command contract: what the B2 base executes for a command, and what it refuses.

One rule for every package that sends, executes, simulates or reads back a wheel
command. The driver's gate, the virtual human, the dataset reader and the live
HPPN all call judge_command, so a command means the same motion everywhere: the
base refuses (and stops on) a non-finite value, a stop degree outside [0, 1], a
wheel speed beyond reject_wheel_radps or a stale stamp; it stops on a stop
request; it clamps a speed beyond max_wheel_radps and executes the rest as sent.

What the HPPN was trained on is another matter: the collection range the
policies map into is the paper's (paper.COLLECT_WHEEL_MIN_RADPS and _MAX_RADPS),
or another a dataset was collected over (check_wheel_range: inside what the base
executes).
"""

from dataclasses import dataclass
import enum
import math

import numpy as np

from guide_common import paper

MAX_WHEEL_RADPS = 5.0
"""Fastest wheel speed the base executes, rad/s at the wheel: faster commands are clamped."""
REJECT_WHEEL_RADPS = 2.0 * MAX_WHEEL_RADPS
"""A command faster than this is out of range, rad/s: refused, and the base stops."""
COMMAND_TIMEOUT_S = 2.0 * paper.STEP_S
"""No command for this long stops the base (the watchdog), s."""
STAMP_TOLERANCE_S = 0.1
"""Clock offset allowed between a command's sender and its receiver, s."""
ABLATION_WHEEL_MIN_RADPS = 1.0
"""The floor of the ablations' wider collection range, rad/s (guide_eval.ablations): 40 %
of the paper's 2.5 (~0.08 m/s at the wheel against ~0.19), so a guide may slow down."""


def check_wheel_range(lo, hi):
    """Return (lo, hi) as floats, rad/s, if 0 < lo < hi <= MAX_WHEEL_RADPS; else ValueError.

    A collection range and a policy's map: nothing faster than the base executes.
    """
    lo, hi = float(lo), float(hi)
    if not (0.0 < lo < hi <= MAX_WHEEL_RADPS):
        raise ValueError(f'a wheel range needs 0 < min < max <= {MAX_WHEEL_RADPS:g} rad/s, '
                         f'not {lo:g}..{hi:g}')
    return lo, hi


class Refusal(enum.Enum):
    """Why a command was refused; the value is the diagnostic key."""

    NON_FINITE = 'non_finite'
    BAD_STOP_DEGREE = 'bad_stop_degree'
    OUT_OF_RANGE = 'out_of_range'
    STALE = 'stale_command'


class CommandRefused(ValueError):
    """A command the base refuses (it stops instead); the message says why."""

    def __init__(self, refusal: Refusal, message: str):
        super().__init__(message)
        self.refusal = refusal


@dataclass(frozen=True)
class CommandLimits:
    """The figures of the contract; the defaults are the robot's."""

    max_wheel_radps: float = MAX_WHEEL_RADPS
    """Commands above this (rad/s at the wheel) are clamped to it."""
    reject_wheel_radps: float = REJECT_WHEEL_RADPS
    """Commands above this are out of range: refused, and the base stops."""
    command_timeout_s: float = COMMAND_TIMEOUT_S
    """The watchdog stops the base when no command arrived for this long, s."""
    stop_threshold: float = paper.STOP_THRESHOLD
    """stop_degree above this stops the base."""
    stamp_tolerance_s: float = STAMP_TOLERANCE_S
    """A command stamped more than command_timeout_s + this in the past, or more than this
    in the future, is stale, s."""

    def problems(self) -> list[str]:
        """Every figure the contract cannot hold with, one phrase each."""
        out = []
        for name in ('max_wheel_radps', 'reject_wheel_radps', 'command_timeout_s'):
            value = getattr(self, name)
            if not _is_number(value) or not math.isfinite(value) or value <= 0:
                out.append(f'{name} must be a finite number > 0 (got {value!r})')
        if not (_is_number(self.stamp_tolerance_s) and 0.0 <= self.stamp_tolerance_s < math.inf):
            out.append(f'stamp_tolerance_s must be a finite number >= 0 '
                       f'(got {self.stamp_tolerance_s!r})')
        if not (_is_number(self.stop_threshold) and 0 <= self.stop_threshold <= 1):
            out.append(f'stop_threshold must be within [0, 1] (got {self.stop_threshold!r})')
        if not out and self.reject_wheel_radps < self.max_wheel_radps:
            out.append(f'reject_wheel_radps ({self.reject_wheel_radps}) must not be below '
                       f'max_wheel_radps ({self.max_wheel_radps})')
        return out


LIMITS = CommandLimits()
"""The robot's contract."""


@dataclass(frozen=True)
class Verdict:
    """What the base does with an accepted command."""

    left_radps: float
    right_radps: float
    """The wheel speeds it executes, rad/s (zero on a stop request)."""
    stop: bool = False
    """The command asked for a stop (stop_degree above the threshold)."""
    clamped: bool = False
    """A wheel speed was beyond max_wheel_radps and was clamped to it."""

    @property
    def action(self) -> np.ndarray:
        """(left, right) executed, rad/s, as float64."""
        return np.array([self.left_radps, self.right_radps], dtype=np.float64)


def _is_number(value) -> bool:
    return isinstance(value, (int, float))


def judge_command(left_radps, right_radps, stop_degree, limits: CommandLimits = LIMITS,
                  stamp_age_s: float | None = None) -> Verdict:
    """Judge one wheel command; return what the base executes, or raise CommandRefused.

    stamp_age_s: how long ago the command was stamped, by the receiver's clock (None
    where no clock applies, e.g. reading a bag back). The checks run in this order,
    so a command with several faults is refused for the first: non-finite, stop
    degree outside [0, 1], out of range, stale.
    """
    values = (left_radps, right_radps, stop_degree)
    if not all(_is_number(v) and math.isfinite(v) for v in values):
        raise CommandRefused(Refusal.NON_FINITE, f'non-finite command (left={left_radps}, '
                             f'right={right_radps}, stop_degree={stop_degree})')
    if not 0.0 <= stop_degree <= 1.0:
        raise CommandRefused(Refusal.BAD_STOP_DEGREE,
                             f'stop_degree {stop_degree} outside [0, 1]')
    if max(abs(left_radps), abs(right_radps)) > limits.reject_wheel_radps:
        raise CommandRefused(Refusal.OUT_OF_RANGE, f'out-of-range command '
                             f'(left={left_radps:.3f}, right={right_radps:.3f} rad/s; '
                             f'limit {limits.reject_wheel_radps} rad/s)')
    if stamp_age_s is not None:
        oldest = limits.command_timeout_s + limits.stamp_tolerance_s
        if not math.isfinite(stamp_age_s) or stamp_age_s > oldest \
                or stamp_age_s < -limits.stamp_tolerance_s:
            raise CommandRefused(Refusal.STALE, f'stale command (stamped {stamp_age_s:.2f} s '
                                 f'ago; accepted -{limits.stamp_tolerance_s:.2f} to '
                                 f'{oldest:.2f} s)')
    if stop_degree > limits.stop_threshold:
        return Verdict(0.0, 0.0, stop=True)
    cap = limits.max_wheel_radps
    left, right = max(-cap, min(cap, left_radps)), max(-cap, min(cap, right_radps))
    return Verdict(left, right, clamped=(left, right) != (left_radps, right_radps))


def stamp_age_s(now_ns: int, sec: int, nanosec: int) -> float:
    """How long ago a header stamp (sec, nanosec) was, s, by a receiver's clock at now_ns.

    Plain integer arithmetic on the message's fields: any int32 sec (a negative one
    too, which rclpy's Time refuses with a ValueError) and any uint32 nanosec give an
    age, so a sender's broken clock is a stale command, never an exception.
    """
    return (int(now_ns) - (int(sec) * 1_000_000_000 + int(nanosec))) * 1e-9


def executed_action(left_radps, right_radps, stop_degree,
                    limits: CommandLimits = LIMITS) -> np.ndarray:
    """(left, right) the base executes for a command, rad/s: zeros for a refusal or a stop.

    For a world that moves as the base would (the virtual human); a caller that must
    report refusals calls judge_command.
    """
    try:
        return judge_command(left_radps, right_radps, stop_degree, limits).action
    except CommandRefused:
        return np.zeros(2)
