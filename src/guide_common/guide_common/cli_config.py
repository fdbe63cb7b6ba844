"""A command line generated from a config dataclass: one option per field, its docstring the help.

The trainers keep their settings in a dataclass whose fields each carry a string
literal right after them (an attribute docstring). ConfigArguments turns such a class
into argparse options, so a field's name, type, default and description are written
once: `held_out: list` becomes `--held-out ID ...`, a field without a default a
required option, `show_progress: bool = True` a `--no-show-progress` switch that
turns it off (or the flag given), `int | None` an int option defaulting to None,
`tuple[float, ...]` a list of floats, a nested dataclass its fields prefixed with its
name. Option gives what the field alone does not say: another flag, a metavar, the
choices.
"""

import argparse
import ast
from dataclasses import MISSING, dataclass, fields, is_dataclass, replace
import inspect
import textwrap
import types
import typing


@dataclass(frozen=True)
class Option:
    """How one field shows on the command line, where its name, type and docstring do not say."""

    flag: str = ''
    """The option string ('' : `--` and the field's name with dashes)."""
    metavar: str = ''
    choices: tuple = ()
    help: str = ''
    """Help that replaces the field's docstring ('': the docstring)."""
    required: bool = False
    """Ask for the field although the dataclass has a default for it."""


def field_docs(cls) -> dict:
    """Return {field name: its attribute docstring, on one line} of a dataclass and its bases."""
    docs = {}
    for klass in reversed(cls.__mro__):
        if not is_dataclass(klass):
            continue
        tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        body = tree.body[0].body
        for stmt, after in zip(body, body[1:]):
            if (isinstance(stmt, ast.AnnAssign) and isinstance(stmt.target, ast.Name)
                    and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                    and isinstance(after.value.value, str)):
                docs[stmt.target.id] = ' '.join(inspect.cleandoc(after.value.value).split())
    return docs


def _unwrap_optional(hint):
    """Return (X, True) for Optional[X] / X | None, else (hint, False)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _default(f):
    if f.default is not MISSING:
        return f.default
    if f.default_factory is not MISSING:
        return f.default_factory()
    return MISSING


class ConfigArguments:
    """Options generated from a config dataclass, and the config built back from parsed args.

    options: {field: Option}; skip: fields left off the command line (they keep their
    defaults, or take what config() is given). Every option needs a help text: a
    field without a docstring or an Option.help is refused when the parser is built.
    """

    def __init__(self, config_class, options=None, skip=()):
        self.config_class = config_class
        self.options = dict(options or {})
        self.skip = set(skip)

    def parser(self, prog: str, doc: str, example: str) -> argparse.ArgumentParser:
        """Return a command's parser: doc's first line, every field, defaults shown, an example."""
        return self.add_to(argparse.ArgumentParser(
            prog=prog, description=doc.splitlines()[0],
            formatter_class=argparse.ArgumentDefaultsHelpFormatter, epilog=f'example: {example}'))

    def add_to(self, parser: argparse.ArgumentParser, prefix=''):
        """Add an option for every field of the config class (and of nested dataclasses)."""
        self._add(parser, self.config_class, prefix)
        return parser

    def _add(self, parser, cls, prefix):
        docs = field_docs(cls)
        hints = typing.get_type_hints(cls)
        for f in fields(cls):
            name = prefix + f.name
            if name in self.skip:
                continue
            hint = hints[f.name]
            if is_dataclass(hint):
                self._add(parser, hint, name + '.')
                continue
            option = self.options.get(name, Option())
            if prefix and hint is not bool and not option.metavar:
                option = replace(option, metavar=f.name.upper())
            text = option.help or docs.get(f.name, '')
            if not text:
                raise ValueError(f'{cls.__name__}.{f.name}: no docstring or Option.help to '
                                 'use as its help')
            flags, kwargs = self._argument(name, hint, _default(f), option)
            if kwargs['dest'].startswith('no_') and not option.help:
                text = f'turn off {f.name}: {text}'
            parser.add_argument(*flags, help=text.replace('%', '%%'), **kwargs)

    def _argument(self, name, hint, default, option):
        """Return the option strings and add_argument keywords of one field."""
        flag = option.flag or '--' + name.replace('.', '-').replace('_', '-')
        kwargs = {'dest': _dest(name)}
        if option.metavar:
            kwargs['metavar'] = option.metavar
        if option.choices:
            kwargs['choices'] = list(option.choices)
        required = default is MISSING or option.required
        if hint is bool:
            if required:
                raise ValueError(f'{name}: a bool field needs a default')
            kwargs['action'] = 'store_true'
            kwargs['default'] = False
            if default:
                flag = option.flag or '--no-' + flag[2:]
                kwargs['dest'] = _dest(name, negated=True)
            return [flag], kwargs
        if required:
            kwargs.update(required=True, default=argparse.SUPPRESS)
        else:
            kwargs['default'] = default
        hint, _ = _unwrap_optional(hint)
        origin = typing.get_origin(hint) or hint
        if origin in (list, tuple):
            args = [a for a in typing.get_args(hint) if a is not Ellipsis]
            kwargs['type'] = args[0] if args else str
            fixed = origin is tuple and typing.get_args(hint) and \
                Ellipsis not in typing.get_args(hint)
            kwargs['nargs'] = len(args) if fixed else ('+' if required else '*')
        elif origin in (int, float, str):
            kwargs['type'] = origin
        else:
            raise ValueError(f'{name}: no command-line form for a field of type {hint!r}')
        return [flag], kwargs

    def config(self, args: argparse.Namespace, **given):
        """Return the config class built from parsed args; given: values of skipped fields."""
        return self._build(self.config_class, args, '', given)

    def _build(self, cls, args, prefix, given):
        hints = typing.get_type_hints(cls)
        values = {}
        for f in fields(cls):
            name = prefix + f.name
            hint = hints[f.name]
            if name in given:
                values[f.name] = given[name]
            elif name in self.skip:
                continue
            elif is_dataclass(hint):
                values[f.name] = self._build(hint, args, name + '.', given)
            elif hasattr(args, _dest(name, negated=True)):
                values[f.name] = not getattr(args, _dest(name, negated=True))
            else:
                value = getattr(args, _dest(name))
                plain, _ = _unwrap_optional(hint)
                if (typing.get_origin(plain) or plain) is tuple and value is not None:
                    value = tuple(value)
                values[f.name] = value
        return cls(**values)


def _dest(name, negated=False):
    dest = name.replace('.', '__')
    return 'no_' + dest if negated else dest
