"""The HPPN step in plain numpy, from the same checkpoint as the torch model.

The live node and the batched simulator step the LSTMs one 250 ms step at a
time; at batch 1 a numpy step costs a fraction of a torch call's overhead, and
at batch 512 float32 halves the matmul time. Gate order and equations follow
torch.nn.LSTM (i, f, g, o). The sigmoid gates are computed as
0.5 * tanh(x / 2) + 0.5 with the 1/2 folded into their weights at load, so one
tanh covers all four gates of a layer.

kernel='torch' runs the cells of each LSTM of at least TORCH_MIN_HIDDEN units
as one torch.lstm_cell call instead (the same equations on the same weights,
gates and cell update fused in one kernel): on the 64-unit human LSTM at batch
256-512 in float32 that is about 25 % under the numpy cell's time, which is what
the CMA-ES simulator uses. A torch call costs ~25 us more than numpy's few small
operations, more than it saves on the 8-unit robot LSTM, which stays numpy. The
arrays in and out stay numpy (shared memory, no copies of the inputs).
"""

import numpy as np
import torch

from guide_hppn import checkpoint
from guide_hppn.hppn import ACTION, HPPN, POSE_OUT, HppnConfig

KERNELS = ('numpy', 'torch')
TORCH_MIN_HIDDEN = 32
"""kernel='torch' uses torch.lstm_cell for LSTMs of this many hidden units or more."""


class _Lstm:
    def __init__(self, sd, prefix, layers, dtype, kernel='numpy', input_norm=None):
        """input_norm (mean, std), float64: folded into layer 0, which then reads raw inputs."""
        self.layers = []
        self.torch_layers = []
        for k in range(layers):
            w_ih = sd[f'{prefix}.weight_ih_l{k}'].T.copy()
            w_hh = sd[f'{prefix}.weight_hh_l{k}'].T.copy()
            bias = sd[f'{prefix}.bias_ih_l{k}'] + sd[f'{prefix}.bias_hh_l{k}']
            if k == 0 and input_norm is not None:
                # ((x - mean) / std) @ W = x @ (W / std) - (mean / std) @ W
                mean, std = input_norm
                bias = bias - (mean / std) @ w_ih
                w_ih = w_ih / std[:, None]
            n = w_hh.shape[0]
            if kernel == 'torch' and n >= TORCH_MIN_HIDDEN:
                self.torch_layers.append(tuple(torch.from_numpy(np.ascontiguousarray(
                    a, dtype=dtype)) for a in (w_ih.T, w_hh.T, bias)))
            scale = np.full(4 * n, 0.5)
            scale[2 * n:3 * n] = 1.0
            self.layers.append(((w_ih * scale).astype(dtype), (w_hh * scale).astype(dtype),
                                (bias * scale).astype(dtype)))
        self.hidden = self.layers[0][1].shape[0]
        self.dtype = dtype

    def zero_state(self, batch):
        shape = (len(self.layers), batch, self.hidden)
        return np.zeros(shape, self.dtype), np.zeros(shape, self.dtype)

    def step(self, x, state):
        if self.torch_layers:
            return self._step_torch(x, state)
        h, c = state
        h_new, c_new = np.empty_like(h), np.empty_like(c)
        n = self.hidden
        for k, (w_ih, w_hh, bias) in enumerate(self.layers):
            t = x @ w_ih
            t += h[k] @ w_hh
            t += bias
            np.tanh(t, out=t)
            g = t[:, 2 * n:3 * n]
            t[:, :2 * n] *= 0.5
            t[:, :2 * n] += 0.5
            t[:, 3 * n:] *= 0.5
            t[:, 3 * n:] += 0.5
            c_k = t[:, n:2 * n] * c[k]
            c_k += t[:, :n] * g
            c_new[k] = c_k
            h_new[k] = t[:, 3 * n:] * np.tanh(c_k)
            x = h_new[k]
        return x, (h_new, c_new)

    def _step_torch(self, x, state):
        # No autograd context needed: nothing here requires grad, so nothing is recorded.
        h, c = state
        x = torch.from_numpy(np.ascontiguousarray(x, dtype=self.dtype))
        hs, cs = [], []
        for k, (w_ih, w_hh, bias) in enumerate(self.torch_layers):
            x, c_k = torch.lstm_cell(x, (torch.from_numpy(np.ascontiguousarray(h[k])),
                                         torch.from_numpy(np.ascontiguousarray(c[k]))),
                                     w_ih, w_hh, bias)
            hs.append(x)
            cs.append(c_k)
        h_new = torch.stack(hs).numpy()
        return h_new[-1], (h_new, torch.stack(cs).numpy())


class NumpyHppn:
    """HPPN.step in numpy, batched over the first axis. Physical units in and out.

    dtype is the arithmetic of the LSTMs and heads (float64 for the live node,
    float32 for the batched simulator); inputs are cast to it. kernel: 'numpy'
    or 'torch' (the LSTM cells as torch.lstm_cell calls; see the module).
    """

    def __init__(self, ckpt: dict, dtype=np.float64, source='checkpoint', kernel='numpy'):
        """Build from a checkpoint dict through the strict loader (checkpoint.build).

        A checkpoint with a wrong kind, version, config, key, shape or dtype, or
        non-finite weights, is a CheckpointError naming source and the fault.
        """
        if kernel not in KERNELS:
            raise ValueError(f'kernel must be one of {KERNELS}, not {kernel!r}')
        self.dtype = np.dtype(dtype)
        self.kernel = kernel
        model = checkpoint.build(ckpt, 'hppn', HPPN, HppnConfig, source)
        sd = {k: v.detach().cpu().numpy().astype(np.float64) for k, v in
              model.state_dict().items()}
        self.config = model.config
        layers = self.config.layers
        norm = {name: (sd[f'norm_{name}.mean'], sd[f'norm_{name}.std'])
                for name in ('action', 'response', 'motion', 'pose', 'delta')}
        # The normalisers are folded into the weights (in float64, then cast): the LSTMs
        # read physical inputs and the heads write physical outputs, two fewer passes
        # over the batch per input and output.
        self.robot = _Lstm(sd, 'robot.lstm', layers, self.dtype, kernel, norm['action'])
        both = tuple(np.concatenate([a, r]) for a, r in zip(norm['action'], norm['response']))
        self.human = _Lstm(sd, 'human.lstm', layers, self.dtype, kernel, both)
        self.robot_head = self._head(sd, 'robot.head', *norm['motion'])
        self.human_head = self._head(sd, 'human.head',
                                     *(np.concatenate([p, d]) for p, d in
                                       zip(norm['pose'], norm['delta'])))

    def _head(self, sd, prefix, mean, std):
        """(W^T, b) of a linear head whose output y * std + mean is folded in."""
        cast = self.dtype.type
        return ((sd[f'{prefix}.weight'].T * std).astype(cast),
                (sd[f'{prefix}.bias'] * std + mean).astype(cast))

    @classmethod
    def load(cls, path, dtype=np.float64, kernel='numpy'):
        return cls(checkpoint.load_raw(path, 'hppn'), dtype, path, kernel)

    def zero_state(self, batch: int = 1):
        return self.robot.zero_state(batch), self.human.zero_state(batch)

    def step(self, action, response, state):
        """(B, 2), (B, 18), state -> motion (B, 3), pose (B, 3), next response (B, 18), state."""
        action = np.asarray(action, dtype=self.dtype).reshape(-1, ACTION)
        response = np.asarray(response).reshape(action.shape[0], -1)
        robot_state, human_state = state
        h_r, robot_state = self.robot.step(action, robot_state)
        h_h, human_state = self.human.step(
            np.concatenate([action, response.astype(self.dtype, copy=False)], axis=1),
            human_state)
        motion = h_r @ self.robot_head[0]
        motion += self.robot_head[1]
        out = h_h @ self.human_head[0]
        out += self.human_head[1]
        # The residual is summed at the precision of the response given (float64 in the
        # simulator), so its rounding does not accumulate over an episode.
        next_response = response + out[:, POSE_OUT:]
        return motion, out[:, :POSE_OUT], next_response, (robot_state, human_state)

    @staticmethod
    def hidden_values(state):
        """(B, 144): h of robot layers 0, 1, then human layers 0, 1."""
        (rh, _), (hh, _) = state
        return np.concatenate([*rh, *hh], axis=1)

    @staticmethod
    def select(state, index):
        """Return the state of the episodes at index (a compacted copy)."""
        return tuple((h[:, index], c[:, index]) for h, c in state)

    @staticmethod
    def concat(states):
        """Return one batch state from several (episodes stacked in order)."""
        return tuple((np.concatenate([s[p][0] for s in states], axis=1),
                      np.concatenate([s[p][1] for s in states], axis=1)) for p in range(2))
