"""The #13 collection path writes what the pre-#13 one wrote, and the same seed the same bag.

The pre-#13 handle, renderer and PNG settings (guide_sim.collect_pre13.PRE13, on
guide_drivers.reference_pre13) record a session; its bag and the new path's are read
back and compared: the same actions and poses (neither the handle nor the camera acts
on the world), forces within the old integrator's error, depth within the sensor noise.
"""

import numpy as np
from rosbags.rosbag2 import Reader

from guide_collect.random_guidance import GuidanceConfig
from guide_common.dataset import read_dataset
from guide_sim.collect import collect_session
from guide_sim.collect_pre13 import PRE13

SHORT = GuidanceConfig(episode_min_s=4.0, episode_max_s=5.0)
SIGMA_PER_MM = 1.425e-6


def messages(bag):
    with Reader(bag) as reader:
        return [(c.topic, t, bytes(raw)) for c, t, raw in reader.messages()]


def test_the_same_seed_writes_the_same_bag(tmp_path):
    for name in ('a', 'b'):
        collect_session(tmp_path / name, seed=6, participant_index=1, episodes=2,
                        depth_step=4, guidance=SHORT)
    assert messages(tmp_path / 'a') == messages(tmp_path / 'b')


def test_new_and_old_paths_record_the_same_session(tmp_path):
    new_bag, old_bag = tmp_path / 'new', tmp_path / 'old'
    collect_session(new_bag, seed=3, participant_index=2, episodes=2, guidance=SHORT)
    collect_session(old_bag, seed=3, participant_index=2, episodes=2, guidance=SHORT,
                    models=PRE13)
    new, old = list(read_dataset(new_bag)), list(read_dataset(old_bag))
    assert [e.episode_id for e in new] == [e.episode_id for e in old] == [0, 1]
    for a, b in zip(new, old):
        np.testing.assert_array_equal(a.action, b.action)
        np.testing.assert_allclose(a.relative_pose, b.relative_pose, atol=1e-9)
        np.testing.assert_allclose(a.robot_motion, b.robot_motion, atol=1e-9)
        # Forces: the old Euler loop's error (and its 24-26 periods a step) only.
        force_error = np.abs(a.force - b.force)
        assert force_error.max() < 0.25 and force_error.mean() < 0.02
        assert np.abs(b.force).mean() > 0.5, 'the comparison is not between zeros'
        # Depth: two draws of the same sensor (see test_depth.py for the per-frame test).
        da, db = a.depth.astype(float), b.depth.astype(float)
        both = (da > 0) & (db > 0)
        mean_z = (da[both] + db[both]) / 2.0
        z = (da[both] - db[both]) / np.sqrt(2.0 * (SIGMA_PER_MM * mean_z ** 2) ** 2 + 1 / 6)
        assert abs(z.mean()) < 0.05 and 0.9 < z.std() < 1.1
        assert abs((da > 0).mean() - (db > 0).mean()) < 0.005
