"""HPPNs for tests: random weights with non-trivial normalisers, and the torch/numpy check."""

import numpy as np
import torch

from guide_hppn import checkpoint
from guide_hppn.hppn import HPPN, HppnConfig
from guide_hppn.hppn_numpy import NumpyHppn


def random_hppn(seed=0):
    torch.manual_seed(seed)
    model = HPPN(HppnConfig())
    g = torch.Generator().manual_seed(seed)
    for norm in (model.norm_action, model.norm_response, model.norm_motion, model.norm_pose,
                 model.norm_delta):
        norm.mean.copy_(torch.randn(norm.mean.shape, generator=g) * 0.1)
        norm.std.copy_(torch.rand(norm.std.shape, generator=g) * 0.1 + 0.05)
    model.norm_action.mean.fill_(3.75)
    model.norm_action.std.fill_(0.7)
    return model.eval()


def save_hppn(model, path):
    checkpoint.save(path, 'hppn', model, {'model': model.config.as_dict()})
    return path


def disagreement_with_torch(path, steps: int = 100, seed: int = 0) -> float:
    """Largest difference between the numpy and torch steps over a closed-loop rollout.

    Both load the checkpoint at path and run `steps` closed-loop steps from the
    same random response with random paper-range actions; every output and
    hidden value is compared.
    """
    np_model = NumpyHppn.load(path)
    torch_model = checkpoint.load_model(path, 'hppn', HPPN, HppnConfig)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(2.5, 5.0, size=(steps, 2))
    r_np = rng.standard_normal((1, np_model.config.response))
    r_t = torch.as_tensor(r_np, dtype=torch.float32)
    state_np, state_t = np_model.zero_state(1), None
    worst = 0.0
    with torch.no_grad():
        for a in actions:
            m1, p1, r_np, state_np = np_model.step(a[None], r_np, state_np)
            m2, p2, r_t, state_t = torch_model.step(torch.as_tensor(a[None], dtype=torch.float32),
                                                    r_t, state_t)
            for x, y in ((m1, m2), (p1, p2), (r_np, r_t),
                         (np_model.hidden_values(state_np), HPPN.hidden_values(state_t))):
                worst = max(worst, float(np.abs(x - y.numpy()).max()))
    return worst
