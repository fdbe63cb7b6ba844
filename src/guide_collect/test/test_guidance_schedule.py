"""The one data-collection schedule: what each 250 ms tick of a session does.

And the random guidance in it, drawn as the paper says: wheel pairs over the whole 2.5-5
rad/s range held 4 to 20 steps (both ends included), episodes spread over 15 to 30 s, each
participant and seed their own guidance, reproducible from the seed, a narrower config
obeyed.
"""


import numpy as np
import pytest

from guide_collect.random_guidance import (
    STOP_COMMAND,
    GuidanceConfig,
    Tick,
    episode_actions,
    participant_id,
    session_rng,
    session_ticks,
)
from guide_common import paper
from guide_common.streams import Purpose, training


def holds_of(actions):
    """Return the lengths of the runs of equal wheel pairs, the last (cut-off) one left out."""
    changes = np.flatnonzero(np.any(np.diff(actions, axis=0) != 0, axis=1)) + 1
    return np.diff(np.concatenate([[0], changes]))


def test_a_session_is_episodes_of_commands_each_closed_by_a_stop_and_a_rest():
    ticks = list(session_ticks(session_rng(0, 1), 3, rest_steps=8))
    assert ticks[-1].done and ticks[-1].command == STOP_COMMAND
    assert ticks[-1] == Tick(STOP_COMMAND, None, 2, -1, 0, done=True)
    rng = session_rng(0, 1)
    k = 0
    for episode in range(3):
        actions = episode_actions(rng)
        assert ticks[k].event == 'start' and ticks[k].episode == episode
        for j, (left, right) in enumerate(actions):
            t = ticks[k + j]
            assert (t.step, t.steps, t.command) == (j, len(actions), (left, right, 0.0))
            assert t.event == ('start' if j == 0 else None)
        k += len(actions)
        assert ticks[k].event == 'stop' and ticks[k].command == STOP_COMMAND
        assert ticks[k] == Tick(STOP_COMMAND, 'stop', episode, -1, len(actions))
        rest = ticks[k + 1:k + 9]
        assert all(t.event is None and t.step == -1 and t.command == STOP_COMMAND for t in rest)
        assert rest == [Tick(STOP_COMMAND, None, episode, -1, len(actions))] * 8
        k += 9
    assert k == len(ticks) - 1


def test_a_session_rests_8_ticks_by_default_and_draws_its_episodes_from_its_config():
    config = GuidanceConfig(wheel_min_radps=3.0, wheel_max_radps=3.5, hold_min_steps=2,
                            hold_max_steps=3, episode_min_s=2.0, episode_max_s=2.5)
    ticks = list(session_ticks(session_rng(0, 1), 2, config))
    rng = session_rng(0, 1)
    first, second = episode_actions(rng, config), episode_actions(rng, config)
    assert [list(t.command[:2]) for t in ticks[:len(first)]] == first.tolist()
    k = len(first) + 1 + 8
    assert ticks[k - 1] == Tick(STOP_COMMAND, None, 0, -1, len(first)), 'a rest of 8 ticks'
    assert ticks[k].event == 'start' and ticks[k].episode == 1
    assert [list(t.command[:2]) for t in ticks[k:k + len(second)]] == second.tolist()


def test_episodes_hold_pairs_4_to_20_steps_in_the_papers_range():
    cfg = GuidanceConfig()
    holds, lengths = [], []
    rng = session_rng(0, 2)
    for _ in range(200):
        a = episode_actions(rng, cfg)
        lengths.append(len(a))
        change = np.flatnonzero(np.any(np.diff(a, axis=0) != 0, axis=1)) + 1
        edges = np.concatenate([[0], change, [len(a)]])
        holds += list(np.diff(edges)[:-1])
        assert a.min() >= cfg.wheel_min_radps and a.max() <= cfg.wheel_max_radps
    assert min(holds) == cfg.hold_min_steps and max(holds) == cfg.hold_max_steps
    assert 60 <= min(lengths) < max(lengths) <= 120 and len(set(lengths)) > 20


def test_holds_cover_4_to_20_steps_inclusive():
    rng = session_rng(0, 0)
    holds = np.concatenate([holds_of(episode_actions(rng)) for _ in range(150)])
    assert holds.min() == 4 and holds.max() == 20
    assert set(range(4, 21)) <= set(holds.tolist())


def test_episode_lengths_spread_over_15_to_30_s():
    rng = session_rng(0, 1)
    lengths = np.array([len(episode_actions(rng)) for _ in range(200)])
    assert lengths.min() >= 60 and lengths.max() <= 120
    assert lengths.min() < 66 and lengths.max() > 114 and len(set(lengths.tolist())) > 30


def test_left_and_right_are_drawn_apart_over_the_whole_range():
    rng = session_rng(3, 0)
    actions = np.concatenate([episode_actions(rng) for _ in range(5)])
    assert np.all(actions[:, 0] != actions[:, 1])
    assert actions.min() >= 2.5 and actions.max() <= 5.0
    assert actions.min() < 2.7 and actions.max() > 4.8


def test_participants_get_different_guidance_and_the_same_seed_the_same():
    a = [t.command for t in session_ticks(session_rng(0, 0), 1)]
    b = [t.command for t in session_ticks(session_rng(0, 1), 1)]
    assert a != b
    assert a == [t.command for t in session_ticks(session_rng(0, 0), 1)]


def test_guidance_config_defaults_are_the_papers_figures():
    c = GuidanceConfig()
    assert (c.wheel_min_radps, c.wheel_max_radps) == (2.5, 5.0)
    assert (c.hold_min_steps, c.hold_max_steps) == (4, 20)
    assert (c.episode_min_s, c.episode_max_s) == (15.0, 30.0)
    assert c.step_s == paper.STEP_S == 0.25


def test_every_participant_and_seed_gets_their_own_guidance():
    first = {(seed, index): episode_actions(session_rng(seed, index))
             for seed in (0, 1) for index in range(4)}
    keys = list(first)
    for i, a in enumerate(keys):
        for b in keys[i + 1:]:
            assert not np.array_equal(first[a][:4], first[b][:4]), (a, b)


def test_a_session_is_reproducible_from_its_seed():
    a = [episode_actions(session_rng(7, 2)) for _ in range(2)]
    b = [episode_actions(session_rng(7, 2)) for _ in range(2)]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert session_rng(7, 2).random() == training(7, 2, Purpose.GUIDANCE).random()
    assert session_rng(7, 2).random() != session_rng(7, 3).random()


def test_episodes_follow_the_documented_draws():
    """Duration, then (hold, pair) draws until the steps are filled; nothing more is drawn."""
    config = GuidanceConfig()
    rng, ref = session_rng(5, 1), session_rng(5, 1)
    for _ in range(30):
        got = episode_actions(rng, config)
        steps = int(round(ref.uniform(15.0, 30.0) / 0.25))
        want, k = [], 0
        while k < steps:
            hold = int(ref.integers(4, 21))
            want += [ref.uniform(2.5, 5.0, size=2)] * hold
            k += hold
        np.testing.assert_array_equal(got, np.array(want[:steps]))


def test_a_narrow_config_is_obeyed():
    config = GuidanceConfig(wheel_min_radps=3.0, wheel_max_radps=3.5, hold_min_steps=2,
                            hold_max_steps=3, episode_min_s=2.0, episode_max_s=2.5)
    rng = np.random.default_rng(0)
    holds = []
    for _ in range(50):
        actions = episode_actions(rng, config)
        assert 8 <= len(actions) <= 10
        assert actions.min() >= 3.0 and actions.max() <= 3.5
        holds += holds_of(actions)[:-1].tolist()
    assert set(holds) == {2, 3}


@pytest.mark.parametrize('seed', [0, 1])
def test_random_guidance_follows_the_paper(seed):
    rng = session_rng(seed, 0)
    config = GuidanceConfig()
    for _ in range(20):
        actions = episode_actions(rng, config)
        assert 60 <= len(actions) <= 120
        assert actions.min() >= 2.5 and actions.max() <= 5.0
        changes = np.flatnonzero(np.any(np.diff(actions, axis=0) != 0, axis=1)) + 1
        holds = np.diff(np.concatenate([[0], changes]))
        assert holds.min() >= 4 and holds.max() <= 20
def test_participants_are_named_p_and_two_digits_in_the_episode_events():
    assert [participant_id(i) for i in (0, 3, 12)] == ['P00', 'P03', 'P12']
