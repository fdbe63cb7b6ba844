"""fit_classical on the tiny dataset, as the demo runs it.

Parameters from the bags and the grid, a checkpoint that loads as a policy with its HPPN,
and nothing from the held-out participant.
"""

import subprocess

from guide_hppn import checkpoint
from guide_policy.classical import ClassicalGuide
from guide_policy.fit_classical import GRID
from guide_policy.policy import load_policy
from helpers.procs import executable


def test_fit_classical_writes_a_guide_from_the_bags_and_the_grid(tiny_models, tmp_path):
    out = tmp_path / 'classical.pt'
    result = subprocess.run(
        [executable('guide_policy', 'fit_classical'), '--data', str(tiny_models['data']),
         '--hppn', str(tiny_models['hppn']), '--vae', str(tiny_models['vae']),
         '--held-out', 'P02', '--paths', '8', '--out', str(out)],
        capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert 'fit_classical: lead' in result.stdout and str(out) in result.stdout
    hppn = checkpoint.load_raw(tiny_models['hppn'], 'hppn')
    guide = load_policy(out, hppn)
    assert isinstance(guide, ClassicalGuide)
    ckpt = checkpoint.load_raw(out, 'policy')
    m, data = ckpt['metrics'], ckpt['data']
    assert data['participants'] == ['P00', 'P01'] and data['held_out'] == ['P02']
    assert len(m['grid']) == len(GRID['cruise_mps']) * len(GRID['lookahead_m']) * \
        len(GRID['shift_tau_s'])
    best = max(m['grid'], key=lambda row: row['reward'])
    assert {k: getattr(guide.params, k) for k in GRID} == {k: best[k] for k in GRID}
    assert guide.params.lead_m == m['lead_m'] and 0.5 < m['lead_m'] < 1.1
    assert m['detector']['seen_share'] > 0.9
    assert max(m['detector']['residual_sd_m']) < 0.1
