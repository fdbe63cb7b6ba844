"""Offline collection speed: episodes/s, frames/s, bytes/frame, and the paper-sized projection.

Prints ratios from one run on this machine (machines are noisy; compare runs made together).
"""

import pathlib
import sys
import tempfile

from guide_common import paper
from guide_sim.collect import collect

EPISODES = int(sys.argv[1]) if len(sys.argv) > 1 else 4


def main():
    with tempfile.TemporaryDirectory() as tmp:
        one = collect(pathlib.Path(tmp) / 'one', participants=2, episodes=EPISODES,
                      show_progress=False, jobs=1)
        two = collect(pathlib.Path(tmp) / 'two', participants=2, episodes=EPISODES,
                      show_progress=False, jobs=2)
    paper_episodes = paper.PAPER_PARTICIPANTS * paper.PAPER_EPISODES_PER_PARTICIPANT
    frames_per_episode = one.frames / one.episodes
    print('bench_collect: offline collection (full 640 x 480 depth, PNG, mcap)')
    print(f'  1 job : {one.line()}')
    print(f'  2 jobs: {two.line()}')
    print(f'  parallel speed-up: {one.seconds / two.seconds:.2f}x on 2 jobs')
    for name, s in (('1 job', one), ('2 jobs', two)):
        hours = paper_episodes / (s.episodes / s.seconds) / 3600.0
        gigabytes = paper_episodes * frames_per_episode * s.bytes / s.frames / 1e9
        print(f'  paper-sized dataset ({paper.PAPER_PARTICIPANTS} x '
              f'{paper.PAPER_EPISODES_PER_PARTICIPANT} = {paper_episodes} episodes, '
              f'~{paper_episodes * frames_per_episode / 1e3:.0f}K frames) with {name}: '
              f'{hours:.2f} h, {gigabytes:.1f} GB')
    print(f'  real time ratio: {one.steps * paper.STEP_S / one.seconds:.1f}x faster than the '
          f'robot (1 job)')


if __name__ == '__main__':
    main()
