"""The parameter rules of guide_common.params: what each allows, what it says, one line."""

import math

import pytest

from guide_common import params
from guide_common.params import (
    ExistingFile,
    ExistingFolder,
    Flag,
    FrameId,
    Integer,
    NewPath,
    Number,
    OneOf,
    Param,
    ParameterError,
    Text,
    Topic,
    Vector,
)


def allowed(rule, value):
    try:
        return rule.convert(value)
    except params.Refused:
        return 'refused'


@pytest.mark.parametrize('rule, ok, bad', [
    (params.positive(12.0, 'N'), [1e-9, 1, 12, 12.0], [0, 0.0, -1, 12.0001, math.nan, math.inf,
                                                        True, '1', None, [1.0]]),
    (Number(0.0, 1.0), [0, 0.0, 1, 0.5], [-1e-12, 1.0000001, -math.inf]),
    (Number(100.0, 4000.0, hi_open=True), [100, 3999.9], [99.9, 4000.0]),
    (Number(), [-1e300, 0, 5], [math.nan, 'x']),
    (Integer(1, 10), [1, 10], [0, 11, 1.0, 5.5, True, '3', None]),
    (Integer(-1), [-1, 0, 10 ** 9], [-2]),
    (OneOf('dhd', 'sim'), ['dhd', 'sim'], ['DHD', '', 1, None]),
    (OneOf(1, -1), [1, -1, 1.0], [0, 2, True, '1']),
    (OneOf(1.0, -1.0), [1, -1.0], [0.5, False]),
    (Flag(), [True, False], [0, 1, 'true', None]),
    (Text(), ['', 'x'], [1, None, ['a']]),
    (Text(empty=False), ['x'], ['', '  ']),
    (Topic(), ['wheel_cmd', '/diagnostics', 'sim/depth_latent', '~/private', 'a1/b_2'],
     ['', 'a//b', 'a/', '1abc', 'a/2b', 'a b', 'a__b', 'a-b', '//a', 5]),
    (Topic(empty=True), ['', 'x'], ['a b']),
    (FrameId(), ['handle', 'base_link', 'camera_depth_optical_frame'],
     ['', '/odom', 'a b', 3]),
    (Vector(3), [[0, 1, 2], (0.5, -1.0, 2.0)], [[0, 1], [0, 1, 2, 3], [0, math.nan, 1], 'abc',
                                                 3, [True, 0, 0]]),
])
def test_each_rule_allows_what_it_says_and_refuses_the_rest(rule, ok, bad):
    for value in ok:
        assert allowed(rule, value) != 'refused', value
    for value in bad:
        assert allowed(rule, value) == 'refused', value


def test_numbers_come_back_as_floats_and_vectors_as_lists_of_floats():
    assert type(Number(0.0).convert(3)) is float
    assert Vector(2).convert((1, 2)) == [1.0, 2.0]
    assert type(Integer(0).convert(3)) is int
    assert OneOf(1.0, -1.0).convert(1) == 1.0


def test_files_folders_and_new_paths(tmp_path):
    f = tmp_path / 'model.pt'
    f.write_text('x')
    assert allowed(ExistingFile(), str(f)) == str(f)
    for bad in (str(tmp_path), str(tmp_path / 'missing.pt'), '', 3):
        assert allowed(ExistingFile(), bad) == 'refused'
    assert allowed(ExistingFolder(), str(tmp_path)) == str(tmp_path)
    assert allowed(ExistingFolder(), str(f)) == 'refused'
    assert allowed(NewPath(), str(tmp_path / 'new' / 'bag')) == str(tmp_path / 'new' / 'bag')
    for bad in (str(f), str(tmp_path), '', ' '):
        assert allowed(NewPath(), bad) == 'refused'


@pytest.mark.parametrize('rule, text', [
    (params.positive(12.0, 'N'), 'a finite number in (0, 12] N'),
    (params.positive(), 'a finite number > 0'),
    (Number(0.0, unit='s'), 'a finite number >= 0 s'),
    (Number(hi=5.0, hi_open=True), 'a finite number < 5'),
    (Number(100.0, 4000.0, unit='Hz'), 'a finite number in [100, 4000] Hz'),
    (Integer(1, 100), 'an integer in [1, 100]'),
    (Integer(-1), 'an integer >= -1'),
    (OneOf('dhd', 'sim'), "one of 'dhd', 'sim'"),
    (OneOf(1, 2, 3), 'one of 1, 2, 3'),
    (OneOf(1, -1), 'one of +1, -1'),
    (Topic(empty=True), "a ROS topic name or '' (off)"),
])
def test_each_rule_says_its_range_in_words(rule, text):
    assert rule.text == text


PARAMS = (
    Param('backend', 'dhd', 'the device', OneOf('dhd', 'sim')),
    Param('k_npm', 500.0, 'stiffness', params.positive(5000.0, 'N/m')),
    Param('library', '/nonexistent/lib', 'the SDK folder', ExistingFolder(),
          when=('backend', ('dhd',))),
    Param('count', 3, 'a count', Integer(1)),
)


def test_check_returns_the_converted_values_and_defaults_fill_what_is_not_given(tmp_path):
    out = params.check('node', PARAMS, {'k_npm': 300, 'library': str(tmp_path)})
    assert out == {'backend': 'dhd', 'k_npm': 300.0, 'library': str(tmp_path), 'count': 3}


def test_one_line_names_every_bad_parameter_its_range_and_its_value():
    with pytest.raises(ParameterError) as err:
        params.check('omega7_spring', PARAMS, {'k_npm': -1.0, 'count': 0})
    assert str(err.value) == (
        'invalid omega7_spring parameters: k_npm must be a finite number in (0, 5000] N/m '
        "(got -1.0); library must be an existing folder when backend is 'dhd' (got "
        "'/nonexistent/lib'); count must be an integer >= 1 (got 0)")
    assert isinstance(err.value, ValueError)


def test_a_conditional_rule_applies_only_under_its_condition():
    out = params.check('node', PARAMS, {'backend': 'sim'})
    assert out['library'] == '/nonexistent/lib'


def test_unknown_names_are_refused_with_the_nearest_known_one():
    with pytest.raises(ParameterError) as err:
        params.check('node', PARAMS, {'backend': 'sim'}, unknown={'k_nmp', 'zzz'})
    assert str(err.value) == ('invalid node parameters: k_nmp is not a parameter of node (did '
                              'you mean k_npm?); zzz is not a parameter of node')


def test_cross_checks_run_once_every_parameter_passed_its_own_rule():
    calls = []

    def cross(p):
        calls.append(dict(p))
        return ['count (3) must exceed k_npm'] if p['count'] < p['k_npm'] else []

    with pytest.raises(ParameterError):
        params.check('node', PARAMS, {'backend': 'sim', 'k_npm': 0.0}, [cross])
    assert calls == []
    with pytest.raises(ParameterError) as err:
        params.check('node', PARAMS, {'backend': 'sim'}, [cross])
    assert str(err.value) == 'invalid node parameters: count (3) must exceed k_npm'
    assert calls[0]['k_npm'] == 500.0


def test_long_lists_are_shown_by_their_length_and_the_description_carries_the_range():
    with pytest.raises(ParameterError) as err:
        params.check('node', (Param('v', [0.0] * 3, 'a vector', Vector(3)),), {'v': [1.0] * 18})
    assert str(err.value).endswith('v must be a list of 3 finite numbers (got a list of 18)')
    assert params.describe(PARAMS[1]) == 'stiffness [a finite number in (0, 5000] N/m]'
    assert PARAMS[2].allowed == "an existing folder when backend is 'dhd'"
