"""The HPPN step in plain numpy, from the same checkpoint as the torch model.

The live node and the batched simulator step the LSTMs one 250 ms step at a
time; at batch 1 a numpy step costs a fraction of a torch call's overhead.
Gate order and equations follow torch.nn.LSTM (i, f, g, o).
"""

import numpy as np

from guide_hppn.checkpoint import CheckpointError, load_raw
from guide_hppn.hppn import ACTION, POSE_OUT, HppnConfig


def _sigmoid(x):
    return 0.5 * (np.tanh(0.5 * x) + 1.0)


class _Lstm:
    def __init__(self, sd, prefix, layers):
        self.layers = []
        for k in range(layers):
            w_ih = sd[f'{prefix}.weight_ih_l{k}']
            w_hh = sd[f'{prefix}.weight_hh_l{k}']
            bias = sd[f'{prefix}.bias_ih_l{k}'] + sd[f'{prefix}.bias_hh_l{k}']
            self.layers.append((w_ih.T.copy(), w_hh.T.copy(), bias))
        self.hidden = self.layers[0][1].shape[0]

    def zero_state(self, batch):
        shape = (len(self.layers), batch, self.hidden)
        return np.zeros(shape), np.zeros(shape)

    def step(self, x, state):
        h, c = state
        h_new, c_new = np.empty_like(h), np.empty_like(c)
        n = self.hidden
        for k, (w_ih, w_hh, bias) in enumerate(self.layers):
            gates = x @ w_ih + h[k] @ w_hh + bias
            i = _sigmoid(gates[:, :n])
            f = _sigmoid(gates[:, n:2 * n])
            g = np.tanh(gates[:, 2 * n:3 * n])
            o = _sigmoid(gates[:, 3 * n:])
            c_new[k] = f * c[k] + i * g
            h_new[k] = o * np.tanh(c_new[k])
            x = h_new[k]
        return x, (h_new, c_new)


class NumpyHppn:
    """HPPN.step in numpy, batched over the first axis. Physical units in and out."""

    def __init__(self, ckpt: dict):
        sd = {k: v.detach().cpu().numpy().astype(np.float64) for k, v in
              ckpt['state_dict'].items()}
        self.config = HppnConfig(**ckpt['config']['model'])
        layers = self.config.layers
        self.robot = _Lstm(sd, 'robot.lstm', layers)
        self.human = _Lstm(sd, 'human.lstm', layers)
        self.robot_head = (sd['robot.head.weight'].T.copy(), sd['robot.head.bias'])
        self.human_head = (sd['human.head.weight'].T.copy(), sd['human.head.bias'])
        self.norm = {name: (sd[f'norm_{name}.mean'], sd[f'norm_{name}.std'])
                     for name in ('action', 'response', 'motion', 'pose', 'delta')}
        if self.robot.hidden != self.config.robot_hidden or \
                self.human.hidden != self.config.human_hidden:
            raise CheckpointError('LSTM sizes in the weights differ from the config')

    @classmethod
    def load(cls, path):
        return cls(load_raw(path, 'hppn'))

    def zero_state(self, batch: int = 1):
        return self.robot.zero_state(batch), self.human.zero_state(batch)

    def step(self, action, response, state):
        """(B, 2), (B, 18), state -> motion (B, 3), pose (B, 3), next response (B, 18), state."""
        action = np.asarray(action, dtype=np.float64).reshape(-1, ACTION)
        response = np.asarray(response, dtype=np.float64).reshape(action.shape[0], -1)
        mean, std = self.norm['action']
        a = (action - mean) / std
        mean, std = self.norm['response']
        r = (response - mean) / std
        robot_state, human_state = state
        h_r, robot_state = self.robot.step(a, robot_state)
        h_h, human_state = self.human.step(np.concatenate([a, r], axis=1), human_state)
        motion = h_r @ self.robot_head[0] + self.robot_head[1]
        out = h_h @ self.human_head[0] + self.human_head[1]
        mean, std = self.norm['motion']
        motion = motion * std + mean
        mean, std = self.norm['pose']
        pose = out[:, :POSE_OUT] * std + mean
        mean, std = self.norm['delta']
        next_response = response + out[:, POSE_OUT:] * std + mean
        return motion, pose, next_response, (robot_state, human_state)

    @staticmethod
    def hidden_values(state):
        """(B, 144): h of robot layers 0, 1, then human layers 0, 1."""
        (rh, _), (hh, _) = state
        return np.concatenate([rh.transpose(1, 0, 2).reshape(rh.shape[1], -1),
                               hh.transpose(1, 0, 2).reshape(hh.shape[1], -1)], axis=1)


def disagreement_with_torch(path, steps: int = 100, seed: int = 0) -> float:
    """Largest difference between the numpy and torch steps over a closed-loop rollout.

    Both load the checkpoint at path and run `steps` closed-loop steps from the
    same random response with random paper-range actions; every output and
    hidden value is compared.
    """
    import torch

    from guide_hppn.hppn import HPPN, load_hppn

    np_model, torch_model = NumpyHppn.load(path), load_hppn(path)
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
