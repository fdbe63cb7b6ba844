"""Print what the demo's bags hold: episodes, steps, and each participant's following."""

import sys

import numpy as np

from guide_common.dataset import Report, load_traits, read_dataset


def describe(root):
    report = Report()
    rows = {}
    for ep in read_dataset(root, depth_transform=False, report=report):
        rows.setdefault(ep.participant_id, []).append(ep)
    print(f'{root}: {report.summary()}')
    traits = (load_traits(root) or {}).get('participants', {})
    for pid, episodes in sorted(rows.items()):
        rel = np.concatenate([e.relative_pose[4:] for e in episodes])
        force = np.concatenate([e.force[1:] for e in episodes])
        trait = traits.get(pid, {}).get('lateral_offset_m')
        extra = f', hand offset trait {trait:+.2f} m' if trait is not None else ''
        print(f'  {pid}: {len(episodes)} episodes; walks {-rel[:, 0].mean():.2f} m behind, '
              f"{rel[:, 1].mean():+.2f} m to the robot's left{extra}; "
              f'mean push {np.linalg.norm(force, axis=1).mean():.1f} N')


if __name__ == '__main__':
    for root in sys.argv[1:]:
        describe(root)
