"""The depth camera's person (guide_hppn.depth_person) against the rendered truth.

Scenes are the simulated camera's own (guide_drivers.xtion.depth_render) at full
resolution with sensor noise, reduced to the VAE's grid as the robot does: the
detector must find the torso centre where the participants stand (0.6-0.8 m behind
the base, up to 0.3 m to either side, either hand on the handle), say "not seen" when
nobody is there, and its fit must recover a known offset.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from guide_drivers.xtion.depth_render import Body, figure_scene, render_scene
from guide_hppn import depth_person
from guide_hppn.depth_preprocess import downsample
from guide_sim.participant import participant_traits

IN_RANGE = [(-0.7, 0.0, 0.0), (-0.7, 0.2, 0.0), (-0.8, -0.25, 0.2), (-0.6, 0.1, 0.0),
            (-0.65, -0.3, 0.0), (-0.6, 0.25, 0.1), (-0.75, 0.1, -0.2), (-0.7, 0.3, 0.0)]
TOLERANCE_M = 0.05


def _grid(x, y, theta, hand_side=1.0, half_width=0.21, seed=0):
    scene = figure_scene(x, y, theta, Body(half_width_m=half_width), hand_side=hand_side)
    return downsample(render_scene(scene, rng=np.random.default_rng(seed)))


@pytest.mark.parametrize('hand_side', [1.0, -1.0])
@pytest.mark.parametrize('pose', IN_RANGE)
def test_the_torso_centre_is_found_where_participants_stand(pose, hand_side):
    xy, blocks = depth_person.person_position(_grid(*pose, hand_side=hand_side))
    assert blocks >= 100
    assert np.all(np.abs(xy - np.array(pose[:2])) <= TOLERANCE_M), (pose, xy)


def test_nobody_there_is_not_seen():
    empty = downsample(render_scene(figure_scene(-6.0, 0.0, 0.0), rng=np.random.default_rng(1)))
    xy, blocks = depth_person.person_position(empty)
    assert blocks < depth_person.MIN_BLOCKS and np.all(np.isnan(xy))
    xy, _ = depth_person.person_position(np.zeros((60, 80)))
    assert np.all(np.isnan(xy))


def test_a_wrong_grid_is_refused():
    with pytest.raises(ValueError, match='60 x 80'):
        depth_person.person_position(np.zeros((480, 640)))


def test_the_side_the_image_cuts_off_is_taken_from_the_other_side():
    """A third of the torso out of view: the middle of what is seen would be 0.15 m off.

    (The left hand on the handle: with the right, the arm to the handle widens the seen
    side and the estimate comes out up to 0.06 m short, as rendered at y 0.34-0.42 m.)
    """
    x, y = -0.7, 0.38
    grid = _grid(x, y, 0.0, hand_side=-1.0)
    points, cols = depth_person.torso_blocks(grid)
    assert (cols == 79).any(), 'the scene must reach the image edge'
    naive = 0.5 * sum(np.percentile(points[:, 1], depth_person.EDGE_PERCENTILES))
    xy, _ = depth_person.person_position(grid)
    assert abs(xy[1] - y) < TOLERANCE_M < abs(naive - y)


def _people(first, count, rng):
    """Return depth grids and mocap poses of participants standing at the start.

    The mocap marks a point 0.1 m behind and 0.03 m left of the torso centre.
    """
    frames, truth = [], []
    for i in range(first, first + count):
        t = participant_traits(0, i)
        x, y = -0.25 - t.reach_m - 0.02, -t.lateral_offset_m
        frames.append(_grid(x, y, 0.0, hand_side=t.hand_side,
                            half_width=t.torso_half_width_m, seed=int(rng.integers(1 << 30))))
        truth.append([x - 0.1, y + 0.03, 0.0])
    return SimpleNamespace(depth=np.array(frames), relative_pose=np.array(truth))


def test_the_fit_on_some_people_places_the_mocap_point_on_others():
    rng = np.random.default_rng(2)
    offsets, facts = depth_person.fit_offsets([_people(0, 10, rng)])
    assert facts['seen_share'] == 1.0 and facts['frames'] == 10
    others = _people(10, 6, rng)
    found = np.array([depth_person.person_position(g, offsets)[0] for g in others.depth])
    error = found - others.relative_pose[:, :2]
    assert np.all(np.abs(error.mean(axis=0)) < 0.02), error
    assert np.all(np.abs(error) < TOLERANCE_M), error
