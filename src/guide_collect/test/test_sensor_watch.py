"""The session's stream watch: which silence aborts an episode, and what the abort skips."""

import math

import numpy as np
import pytest

from guide_collect.random_guidance import (
    SensorWatch,
    abort_ticks,
    session_rng,
    session_ticks,
)

TOPICS = ('/handle/force', '/odom')


def test_a_stream_never_seen_or_older_than_the_timeout_is_silent_with_its_age():
    watch = SensorWatch(TOPICS, 1.5)
    watch.seen('/odom', 10.0)
    silent = watch.silent(11.0)
    assert list(silent) == ['/handle/force'] and math.isinf(silent['/handle/force'])
    watch.seen('/handle/force', 11.0)
    assert watch.silent(11.5) == {}
    assert watch.silent(11.5 + 1.0) == {'/odom': pytest.approx(2.5)}
    assert watch.silent(11.0 + 1.5) == {'/odom': pytest.approx(2.5)}, 'force at 1.5 s: not yet'


def test_the_fault_names_each_silent_stream_or_the_guidances_own_stall():
    watch = SensorWatch(TOPICS, 1.0)
    for topic in TOPICS:
        watch.seen(topic, 0.0)
    assert watch.fault(0.9, 0.25) is None
    assert watch.fault(1.2, 0.25) == 'no /handle/force for 1.20 s, /odom for 1.20 s'
    watch.seen('/handle/force', 1.2)
    assert watch.fault(1.3, 0.25) == 'no /odom for 1.30 s'
    assert watch.fault(1.3, 2.0).startswith('random guidance stalled for 2.00 s')


def test_tick_gaps_are_measured_from_the_previous_tick():
    watch = SensorWatch(TOPICS, 1.0)
    assert watch.tick(5.0) == 0.0
    assert watch.tick(5.25) == pytest.approx(0.25)
    assert watch.tick(8.0) == pytest.approx(2.75)


@pytest.mark.parametrize('timeout_s', [0.0, -1.0, float('nan')])
def test_a_watch_needs_a_positive_timeout(timeout_s):
    with pytest.raises(ValueError, match='timeout_s must be positive'):
        SensorWatch(TOPICS, timeout_s)


def test_an_aborted_episode_leaves_the_later_episodes_as_the_seed_draws_them():
    plain = list(session_ticks(session_rng(3, 1), 3, rest_steps=2))
    ticks = session_ticks(session_rng(3, 1), 3, rest_steps=2)
    seen = [next(ticks) for _ in range(5)]
    assert all(t.episode == 0 for t in seen)
    stop = abort_ticks(ticks, 0)
    assert stop.event == 'stop' and stop.episode == 0
    rest = list(ticks)
    later = [t for t in plain if t.episode > 0 or (t.episode == 0 and t.step < 0
                                                    and t.event is None)]
    assert [(t.command, t.event, t.episode, t.step) for t in rest] == \
        [(t.command, t.event, t.episode, t.step) for t in later]
    starts = [t for t in rest if t.event == 'start']
    assert [t.episode for t in starts] == [1, 2]
    assert np.isfinite([t.command for t in rest]).all()
