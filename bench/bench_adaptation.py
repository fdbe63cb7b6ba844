"""Personalisation's time on this machine: a calibration session, adapt_hppn, adapt_policy.

A new person (a simulated participant none of the demo's populations holds) walks the
calibration session (K = 5 random-guidance episodes of 15-30 s, as the data-collection
launch records it); then adapt_hppn and adapt_policy run at their defaults, each timed
from its checkpoints and bags on disk to its checkpoint written. The budget (#26) is
3 minutes for the two together on two cores; the session itself is the person's time,
reported beside it. With the demo's checkpoints (--models, default runs/demo) the
adaptation is the demo's; without them, random weights of the same sizes (the times
hold, the losses say little). Ends with one JSON line.
"""

import argparse
import json
import pathlib
import tempfile
import time

import numpy as np
import torch

BUDGET_S = 180.0
"""adapt_hppn + adapt_policy on two cores (#26)."""
PERSON_INDEX = 90
"""The calibrated person: participant 90 of a seed no demo draws (P90)."""
SEED = 7
CALIBRATION_EPISODES = 5


def _models(folder: pathlib.Path, tmp: pathlib.Path):
    """Return (hppn, vae, generic g_only guide, source): the demo's, or random weights."""
    guide = folder / 'g_only' / 'policy.pt'
    if all(p.is_file() for p in (folder / 'hppn.pt', folder / 'vae.pt', guide)):
        return folder / 'hppn.pt', folder / 'vae.pt', guide, str(folder)
    from guide_common import paper
    from guide_hppn import checkpoint
    from guide_hppn.hppn import HPPN, HppnConfig
    from guide_hppn.vae import VAE, VaeConfig
    from guide_policy.policy import save_linear

    torch.manual_seed(0)
    hppn, vae, guide = tmp / 'hppn.pt', tmp / 'vae.pt', tmp / 'g_only.pt'
    checkpoint.save(vae, 'vae', VAE(VaeConfig()).eval(), {'model': VaeConfig().as_dict()})
    checkpoint.save(hppn, 'hppn', HPPN(HppnConfig()).eval(), {'model': HppnConfig().as_dict()},
                    data={'vae_sha256': checkpoint.load_raw(vae, 'vae')['sha256']})
    params = np.random.default_rng(0).normal(0.0, 0.05, paper.POLICY_PARAMS)
    save_linear(guide, params, {'train': {'reward': 'g_only'}}, {'last': {'sigma': 0.05}},
                data={'hppn_sha256': checkpoint.load_raw(hppn, 'hppn')['sha256']})
    return hppn, vae, guide, 'random weights'


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--models', default='runs/demo', help="folder of the demo's checkpoints")
    a = p.parse_args(argv)
    from guide_hppn.adapt_hppn import STEPS, AdaptHppnConfig, adapt_hppn
    from guide_policy.adapt_policy import AdaptPolicyConfig, adapt_policy
    from guide_sim.collect import collect_session

    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        hppn, vae, guide, source = _models(pathlib.Path(a.models), tmp)
        calibration = tmp / 'calibration'
        began = time.perf_counter()
        session = collect_session(calibration / f'P{PERSON_INDEX}', SEED, PERSON_INDEX,
                                  CALIBRATION_EPISODES)
        session_s = time.perf_counter() - began
        began = time.perf_counter()
        hppn_metrics = adapt_hppn(AdaptHppnConfig(str(hppn), str(vae), [str(calibration)],
                                                  str(tmp / 'hppn_person.pt')))
        hppn_s = time.perf_counter() - began
        began = time.perf_counter()
        policy_metrics = adapt_policy(AdaptPolicyConfig(
            str(guide), str(tmp / 'hppn_person.pt'), str(vae), [str(calibration)],
            str(tmp / 'guide_person'), show_progress=False))
        policy_s = time.perf_counter() - began
    total = hppn_s + policy_s
    figures = {'models': source, 'calibration_episodes': session.episodes,
               'calibration_steps': session.steps, 'calibration_simulated_s': session_s,
               'windows': hppn_metrics['windows'], 'adapt_hppn_steps': STEPS,
               'adapt_hppn_s': hppn_s, 'adapt_hppn_loss': [hppn_metrics['loss_before'],
                                                          hppn_metrics['loss_after']],
               'adapt_policy_generations': policy_metrics['generations'],
               'adapt_policy_s': policy_s, 'adapt_policy_reward': [
                   policy_metrics['first_mean'], policy_metrics['last_mean']],
               'total_s': total, 'budget_s': BUDGET_S, 'total_over_budget': total / BUDGET_S}
    print(f'calibration session: {session.episodes} episodes, {session.steps} steps '
          f'(simulated in {session_s:.1f} s)')
    print(f'adapt_hppn: {hppn_metrics["windows"]} windows, {STEPS} steps, loss '
          f'{hppn_metrics["loss_before"]:.3f} -> {hppn_metrics["loss_after"]:.3f} in '
          f'{hppn_s:.1f} s')
    print(f'adapt_policy: {policy_metrics["generations"]} generations, mean reward '
          f'{policy_metrics["first_mean"]:.1f} -> {policy_metrics["last_mean"]:.1f} in '
          f'{policy_s:.1f} s')
    print(f'adaptation + fine-tuning: {total:.1f} s = {total / BUDGET_S:.2f} x the '
          f'{BUDGET_S:.0f} s budget ({source})')
    print(json.dumps(figures))


if __name__ == '__main__':
    main()
