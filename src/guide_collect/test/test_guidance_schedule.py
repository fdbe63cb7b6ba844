"""The one data-collection schedule: what each 250 ms tick of a session does."""

import numpy as np

from guide_collect.random_guidance import (
    STOP_COMMAND,
    GuidanceConfig,
    episode_actions,
    participant_id,
    session_rng,
    session_ticks,
)


def test_a_session_is_episodes_of_commands_each_closed_by_a_stop_and_a_rest():
    ticks = list(session_ticks(session_rng(0, 1), 3, rest_steps=8))
    assert ticks[-1].done and ticks[-1].command == STOP_COMMAND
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
        rest = ticks[k + 1:k + 9]
        assert all(t.event is None and t.step == -1 and t.command == STOP_COMMAND for t in rest)
        k += 9
    assert k == len(ticks) - 1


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


def test_participants_get_different_guidance_and_the_same_seed_the_same():
    a = [t.command for t in session_ticks(session_rng(0, 0), 1)]
    b = [t.command for t in session_ticks(session_rng(0, 1), 1)]
    assert a != b
    assert a == [t.command for t in session_ticks(session_rng(0, 0), 1)]


def test_participants_are_named_p_and_two_digits_in_the_episode_events():
    assert [participant_id(i) for i in (0, 3, 12)] == ['P00', 'P03', 'P12']
