"""Node parameters written once: name, default, description and the values allowed.

Every node lists its parameters as a tuple of Param, each with a rule (a range,
a type, choices, an existing file or folder, a topic or frame name). Before the
node opens a device, a port or a file, ros_util.declare_parameters declares them
(description and allowed values in the read-only descriptor) and check() here
refuses a bad set: one ParameterError, on one line, naming every bad parameter
with the values it allows and the value it got, then the cross-checks of
parameters against each other. Plain Python, no rclpy: the rules are unit tested
in-process, and tests/test_config.py runs each config YAML through check().
"""

from dataclasses import dataclass
import difflib
import math
import os
import re


class ParameterError(ValueError):
    """A node's parameters it refuses to start with; the text is one line."""


class Refused(Exception):
    """A value a rule does not allow (carries no text: the rule's text says what is)."""


def _is_number(value):
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _bound(value):
    return f'{value:g}' if isinstance(value, float) else str(value)


def _interval(lo, hi, lo_open, hi_open, unit):
    unit = f' {unit}' if unit else ''
    if lo is not None and hi is not None:
        return (f'in {"(" if lo_open else "["}{_bound(lo)}, {_bound(hi)}'
                f'{")" if hi_open else "]"}{unit}')
    if lo is not None:
        return f'{">" if lo_open else ">="} {_bound(lo)}{unit}'
    if hi is not None:
        return f'{"<" if hi_open else "<="} {_bound(hi)}{unit}'
    return f'(any){unit}'


class Rule:
    """What one parameter may be: text says it ('a finite number > 0 s'), convert checks it."""

    text = 'anything'

    def convert(self, value):
        """Return the value as the node uses it; raise Refused when it is not allowed."""
        return value


@dataclass(frozen=True)
class Number(Rule):
    """A finite float (an integer is taken as one) within [lo, hi] (open ends on request)."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ''

    @property
    def text(self):
        bounds = _interval(self.lo, self.hi, self.lo_open, self.hi_open, self.unit)
        return f'a finite number {bounds}'

    def convert(self, value):
        if not _is_number(value) or not math.isfinite(value):
            raise Refused
        value = float(value)
        if self.lo is not None and (value < self.lo or (self.lo_open and value == self.lo)):
            raise Refused
        if self.hi is not None and (value > self.hi or (self.hi_open and value == self.hi)):
            raise Refused
        return value


def positive(hi=None, unit=''):
    """Return the rule of a finite number > 0 (and <= hi)."""
    return Number(0.0, hi, lo_open=True, unit=unit)


@dataclass(frozen=True)
class Integer(Rule):
    """An integer (not a bool, not a float) within [lo, hi]."""

    lo: int | None = None
    hi: int | None = None
    unit: str = ''

    @property
    def text(self):
        return f'an integer {_interval(self.lo, self.hi, False, False, self.unit)}'

    def convert(self, value):
        if not isinstance(value, int) or isinstance(value, bool):
            raise Refused
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise Refused
        return value


class OneOf(Rule):
    """One of a few values; numbers compare by value (1 is 1.0), never a bool for a number."""

    def __init__(self, *choices):
        self.choices = choices

    @property
    def text(self):
        signed = any(_is_number(c) and c < 0 for c in self.choices)
        words = [repr(c) if isinstance(c, str) else f'{c:+g}' if signed else _bound(c)
                 for c in self.choices]
        return 'one of ' + ', '.join(words)

    def convert(self, value):
        for choice in self.choices:
            if isinstance(choice, str) and isinstance(value, str) and value == choice:
                return choice
            if _is_number(choice) and _is_number(value) and value == choice:
                return choice
            if isinstance(choice, bool) and isinstance(value, bool) and value == choice:
                return choice
        raise Refused


class Flag(Rule):
    text = 'true or false'

    def convert(self, value):
        if not isinstance(value, bool):
            raise Refused
        return value


@dataclass(frozen=True)
class Text(Rule):
    """A string; empty only when allowed."""

    empty: bool = True

    @property
    def text(self):
        return 'a string' if self.empty else 'a non-empty string'

    def convert(self, value):
        if not isinstance(value, str) or (not self.empty and not value.strip()):
            raise Refused
        return value


_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
_TOPIC = re.compile(rf'^(~/|/)?{_TOKEN}(/{_TOKEN})*$')


@dataclass(frozen=True)
class Topic(Rule):
    """A ROS 2 topic name, by rcl's rules (substitutions aside).

    Tokens of letters, digits and '_' (not first a digit), '/' between, an optional
    leading '/' or '~/', no repeated '_'.
    """

    empty: bool = False
    """'' allowed (the feature is off)."""

    @property
    def text(self):
        return "a ROS topic name or '' (off)" if self.empty else 'a ROS topic name'

    def convert(self, value):
        if not isinstance(value, str):
            raise Refused
        if value == '' and self.empty:
            return value
        if not _TOPIC.match(value) or '__' in value:
            raise Refused
        return value


class FrameId(Rule):
    """A tf2 frame id: not empty, no whitespace, no leading '/'."""

    text = "a frame id (not empty, no spaces, no leading '/')"

    def convert(self, value):
        if not isinstance(value, str) or not value or value.startswith('/') or \
                any(c.isspace() for c in value):
            raise Refused
        return value


class ExistingFile(Rule):
    text = 'an existing file'

    def convert(self, value):
        if not isinstance(value, str) or not value or not os.path.isfile(value):
            raise Refused
        return value


class ExistingFolder(Rule):
    text = 'an existing folder'

    def convert(self, value):
        if not isinstance(value, str) or not value or not os.path.isdir(value):
            raise Refused
        return value


class NewPath(Rule):
    """A path to create: not empty and nothing there yet."""

    text = 'a path where nothing exists yet'

    def convert(self, value):
        if not isinstance(value, str) or not value.strip() or os.path.lexists(value):
            raise Refused
        return value


@dataclass(frozen=True)
class Vector(Rule):
    """A list of `length` finite numbers, returned as floats."""

    length: int

    @property
    def text(self):
        return f'a list of {self.length} finite numbers'

    def convert(self, value):
        if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
            raise Refused
        values = list(value)
        if len(values) != self.length or not all(_is_number(v) and math.isfinite(v)
                                                  for v in values):
            raise Refused
        return [float(v) for v in values]


@dataclass(frozen=True)
class Param:
    """One node parameter.

    when=(other, values): the rule applies only while the parameter `other` has one of
    values (e.g. a library folder only for the real device's backend).
    """

    name: str
    default: object
    description: str
    rule: Rule
    when: tuple | None = None

    @property
    def allowed(self) -> str:
        """The allowed values in words, with the condition they hold under."""
        if self.when is None:
            return self.rule.text
        other, values = self.when
        return f'{self.rule.text} when {other} is ' + ' or '.join(repr(v) for v in values)


def _shown(value):
    if isinstance(value, (list, tuple)) or type(value).__name__ == 'array':
        value = list(value)
        if len(value) > 6:
            return f'a list of {len(value)}'
    return repr(value)


def problems(parameters, values) -> tuple[dict, list[str]]:
    """Return (the converted values, one phrase per bad parameter) of {name: value}.

    A parameter missing from values takes its default; a rule with a `when` applies only
    under its condition (the value passes unchanged otherwise).
    """
    out, bad = {}, []
    for p in parameters:
        out[p.name] = values.get(p.name, p.default)
    for p in parameters:
        if p.when is not None and out.get(p.when[0]) not in p.when[1]:
            continue
        try:
            out[p.name] = p.rule.convert(out[p.name])
        except Refused:
            bad.append(f'{p.name} must be {p.allowed} (got {_shown(out[p.name])})')
    return out, bad


def check(node_name, parameters, values, cross_checks=(), unknown=()):
    """Return the converted values, or raise one ParameterError naming every problem.

    cross_checks: functions of the converted values returning phrases, run only once
    every parameter passed its own rule. unknown: names given that no parameter has.
    """
    out, bad = problems(parameters, values)
    known = [p.name for p in parameters]
    for name in sorted(unknown):
        near = difflib.get_close_matches(name, known, n=1)
        bad.append(f'{name} is not a parameter of {node_name}'
                   + (f' (did you mean {near[0]}?)' if near else ''))
    if not bad:
        for cross in cross_checks:
            bad += cross(out)
    if bad:
        raise ParameterError(f'invalid {node_name} parameters: ' + '; '.join(bad))
    return out


def describe(param: Param) -> str:
    """Return the description with the values allowed after it."""
    return f'{param.description} [{param.allowed}]'
