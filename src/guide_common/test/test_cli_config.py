"""ConfigArguments: a config dataclass's fields become options, their docstrings the help."""

import argparse
from dataclasses import dataclass, field

import pytest

from guide_common.cli_config import ConfigArguments, Option, field_docs


@dataclass
class Inner:
    width: int = 3
    """Width of the inner thing, px."""


@dataclass
class Config:
    data: list
    """Bag folders."""
    out: str
    """Where to write, 100 % of it."""
    epochs: int = 5
    """Passes over the
    frames (continued on a second line)."""
    lr: float = 0.5
    """Learning rate."""
    mode: str = 'fast'
    """How to run."""
    held_out: list = field(default_factory=list)
    """Participants left out."""
    limit: int | None = None
    """Most steps (None: no limit)."""
    gains: tuple[float, ...] = (1.0, 2.0)
    """Gains per axis."""
    pair: tuple[int, int] = (1, 2)
    """Two ints."""
    verbose: bool = False
    """Say more."""
    show_progress: bool = True
    """Show a progress bar."""
    inner: Inner = field(default_factory=Inner)
    undocumented: int = 1


OPTIONS = {'data': Option(metavar='FOLDER'), 'mode': Option(choices=('fast', 'slow')),
           'show_progress': Option(flag='--no-progress'),
           'undocumented': Option(help='help given here')}


def _parse(argv, **kw):
    cli = ConfigArguments(Config, OPTIONS, **kw)
    parser = cli.add_to(argparse.ArgumentParser(
        prog='t', formatter_class=argparse.ArgumentDefaultsHelpFormatter))
    return cli, parser, parser.parse_args(argv)


def test_field_docs_reads_the_string_after_each_field_on_one_line():
    docs = field_docs(Config)
    assert docs['epochs'] == 'Passes over the frames (continued on a second line).'
    assert docs['data'] == 'Bag folders.'
    assert 'undocumented' not in docs and 'inner' not in docs


def test_the_defaults_give_the_dataclass_defaults_back():
    cli, _, args = _parse(['--data', 'a', 'b', '--out', 'o'])
    assert cli.config(args) == Config(['a', 'b'], 'o')


def test_every_field_type_parses_to_its_value():
    cli, _, args = _parse(['--data', 'a', '--out', 'o', '--epochs', '7', '--lr', '0.25',
                           '--mode', 'slow', '--held-out', 'P1', 'P2', '--limit', '9',
                           '--gains', '3', '4', '5', '--pair', '5', '6', '--verbose',
                           '--no-progress', '--inner-width', '8', '--undocumented', '2'])
    cfg = cli.config(args)
    assert cfg == Config(['a'], 'o', 7, 0.25, 'slow', ['P1', 'P2'], 9, (3.0, 4.0, 5.0), (5, 6),
                         True, False, Inner(8), 2)
    assert isinstance(cfg.gains, tuple) and isinstance(cfg.pair, tuple)


@pytest.mark.parametrize('argv', [['--out', 'o'], ['--data', 'a', '--out', 'o', '--mode', 'x'],
                                  ['--data', 'a', '--out', 'o', '--epochs', '1.5'],
                                  ['--data', 'a', '--out', 'o', '--pair', '1']])
def test_missing_required_fields_and_bad_values_are_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        _parse(argv)
    assert stop.value.code == 2


def test_the_help_is_the_docstring_with_the_default():
    _, parser, _ = _parse(['--data', 'a', '--out', 'o'])
    text = ' '.join(parser.format_help().split())
    assert '--epochs EPOCHS Passes over the frames (continued on a second line). (default: 5)' \
        in text
    assert '--data FOLDER [FOLDER ...] Bag folders.' in text
    assert 'Where to write, 100 % of it.' in text
    assert '--no-progress turn off show_progress: Show a progress bar. (default: False)' in text
    assert '--inner-width WIDTH Width of the inner thing, px. (default: 3)' in text
    assert 'help given here' in text


def test_skipped_fields_are_not_options_and_take_what_config_is_given():
    cli, parser, args = _parse(['--data', 'a', '--out', 'o'], skip=('lr', 'inner'))
    assert '--lr' not in parser.format_help() and '--inner-width' not in parser.format_help()
    assert cli.config(args).lr == 0.5
    assert cli.config(args, lr=0.125).lr == 0.125


def test_a_field_without_help_is_refused():
    with pytest.raises(ValueError, match='undocumented'):
        ConfigArguments(Config).add_to(argparse.ArgumentParser())


def test_a_commands_parser_has_its_name_the_docs_first_line_and_an_example():
    parser = ConfigArguments(Config, OPTIONS).parser(
        'train_x', 'Train x on bags.\n\nMore prose that stays out of --help.', 'train_x --data b')
    text = ' '.join(parser.format_help().split())
    assert text.startswith('usage: train_x ') and 'Train x on bags.' in text
    assert 'More prose' not in text and text.endswith('example: train_x --data b')
    assert '(default: 5)' in text, 'defaults are shown'
    assert parser.parse_args(['--data', 'a', '--out', 'o']).epochs == 5
