"""Named random streams: fixed-length seed vectors, no two streams alike, common numbers shared."""

import itertools

import numpy as np
import pytest

from guide_common.streams import (
    SEED_LENGTH,
    SHARED,
    Population,
    Purpose,
    StreamKey,
    generator,
    seed_sequence,
)


def test_the_trailing_zero_collision_is_real_for_ad_hoc_vectors():
    # Why the module exists: numpy drops trailing zeros of an entropy list.
    a = np.random.SeedSequence([7919, 0, 1, 0]).generate_state(4)
    b = np.random.SeedSequence([7919, 0, 1]).generate_state(4)
    assert a.tolist() == b.tolist()


def test_every_vector_has_one_length_and_ends_in_its_purpose():
    for purpose in Purpose:
        vector = StreamKey(Population.DEVELOPMENT, 0, 3, purpose).vector()
        assert len(vector) == SEED_LENGTH and vector[-1] == int(purpose) != 0


def test_no_two_streams_of_a_run_give_the_same_state():
    keys = [StreamKey(population, run, participant, purpose, policy, path, trial)
            for population, run, participant, purpose, policy, path, trial in itertools.product(
                Population, range(2), range(12), Purpose, range(4), range(8), range(3))]
    states = {tuple(seed_sequence(k).generate_state(4).tolist()) for k in keys}
    assert len(states) == len(keys) == len({k.vector() for k in keys})


def test_a_shared_stream_is_the_same_for_every_policy_that_asks():
    key = StreamKey(Population.CONFIRMATION, 1, 4, Purpose.DEPTH_NOISE, SHARED, 2, 1)
    first = generator(key).normal(size=5)
    generator(StreamKey(Population.CONFIRMATION, 1, 4, Purpose.GAIT)).normal(size=100)
    assert generator(key).normal(size=5).tolist() == first.tolist(), \
        'drawing from another stream does not move this one'


def test_the_populations_are_apart():
    draws = {population: generator(StreamKey(population, 0, 0, Purpose.TRAITS)).random()
             for population in Population}
    assert len(set(draws.values())) == len(Population)


@pytest.mark.parametrize('bad', [{'run': -1}, {'participant': 1.5}, {'trial': -2}])
def test_a_key_part_that_is_not_a_non_negative_integer_is_refused(bad):
    fields = {'population': Population.TRAINING, 'run': 0, 'participant': 0,
              'purpose': Purpose.WORLD} | bad
    with pytest.raises(ValueError, match='integers >= 0'):
        StreamKey(**fields).vector()


def test_a_purpose_outside_the_list_is_refused():
    with pytest.raises(ValueError):
        StreamKey(Population.TRAINING, 0, 0, 0).vector()
