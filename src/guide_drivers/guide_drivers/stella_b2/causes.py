"""Why the B2 stops or refuses, each cause with its diagnostic level and block group.

The level is a property of the cause, never of words in a message, so a
reviewer can read the whole severity table here. Levels take the values of
diagnostic_msgs/DiagnosticStatus (OK 0, WARN 1, ERROR 2).
"""

import enum


class Level(enum.IntEnum):
    OK = 0
    WARN = 1
    ERROR = 2


class Cause(enum.Enum):
    """(key, level, group): group names the block a cause raises ('' when it does not block)."""

    NONE = ('none', Level.OK, '')
    STOP_REQUESTED = ('stop_requested', Level.OK, '')
    """stop_degree above the threshold: the guidance asked for it."""
    WAITING = ('waiting', Level.OK, '')
    """A block lifted; the base stays stopped until a fresh command."""
    SHUTDOWN = ('shutdown', Level.OK, '')
    CLAMPED = ('clamped', Level.WARN, '')
    WATCHDOG = ('watchdog', Level.WARN, '')
    STALE_COMMAND = ('stale_command', Level.WARN, '')
    GRIP_WAITING = ('grip_waiting', Level.WARN, 'grip')
    """No grip heartbeat yet (the handle node is starting)."""
    GRIP_RELEASED = ('grip_released', Level.WARN, 'grip')
    LINK_UNVERIFIED = ('link_unverified', Level.WARN, 'link')
    """A new link, not yet trusted: counting good exchanges."""
    STOP_UNCONFIRMED = ('stop_unconfirmed', Level.WARN, '')
    NON_FINITE = ('non_finite', Level.ERROR, '')
    OUT_OF_RANGE = ('out_of_range', Level.ERROR, '')
    BAD_STOP_DEGREE = ('bad_stop_degree', Level.ERROR, '')
    GRIP_STALE = ('grip_stale', Level.ERROR, 'grip')
    """The grip heartbeat stopped: the handle node died or stalled."""
    LINK_FAULT = ('link_fault', Level.ERROR, 'link')
    LINK_ESCALATED = ('link_escalated', Level.ERROR, 'link')
    """Repeated link faults: stopped until a quiet period passes."""
    LINK_LOST = ('link_lost', Level.ERROR, 'link')
    BASE_FAULT = ('base_fault', Level.ERROR, 'base')
    CONTROL_STALL = ('control_stall', Level.ERROR, '')
    """The driver's own loop stalled (the supervisor stopped the base)."""
    FAULT_STOP_UNCONFIRMED = ('fault_stop_unconfirmed', Level.ERROR, '')
    """A stop sent while the base reports a fault did not take: resent (an overloaded or
    faulting base that still turns is worse than a lost stop on a healthy one)."""
    STOP_FAILED = ('stop_failed', Level.ERROR, '')
    """Stops resent and still running: only the hardware e-stop is left."""

    def __init__(self, key: str, level: Level, group: str):
        self.key = key
        self.level = level
        self.group = group
