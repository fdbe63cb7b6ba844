"""Linear probe: how much of the person's relative pose the 16-d depth latent carries.

Least squares from the latent (plus a bias) to (x, y, theta) in the robot frame,
fitted on training participants and scored by R^2 on held-out ones.
"""

import numpy as np

TARGETS = ('x_m', 'y_m', 'theta_rad')


def fit(latents, targets):
    x = np.hstack([latents, np.ones((len(latents), 1))])
    weights, *_ = np.linalg.lstsq(x, targets, rcond=None)
    return weights


def r2(weights, latents, targets):
    x = np.hstack([latents, np.ones((len(latents), 1))])
    pred = x @ weights
    ss_res = ((targets - pred) ** 2).sum(axis=0)
    ss_tot = ((targets - targets.mean(axis=0)) ** 2).sum(axis=0)
    scores = {name: float(1.0 - a / b) for name, a, b in zip(TARGETS, ss_res, ss_tot)}
    # The position as one 2-D quantity: residual and total variance pooled over x and y.
    scores['position_2d'] = float(1.0 - ss_res[:2].sum() / ss_tot[:2].sum())
    return scores


def probe(train_latents, train_poses, test_latents, test_poses):
    """R^2 per pose component, and of the 2-D position, on the test set."""
    return r2(fit(train_latents, train_poses), test_latents, test_poses)
