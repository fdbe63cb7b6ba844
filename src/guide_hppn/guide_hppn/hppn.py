"""The human path prediction network (HPPN): two independent LSTM parts.

Robot part: action (2) -> 2 LSTM layers x 8 -> next robot motion (dx, dy, dtheta).
Human part: action (2) + response (force 2 + depth latent 16) -> 2 LSTM layers x 64
-> next human-robot relative pose (x, y, theta) and the change of the response
(a residual: next response = response + delta), so it runs closed-loop as a
simulator from actions alone. Every input and output is normalised with
statistics stored beside the weights. The same modules run whole sequences
(training) and single steps with carried (h, c) state (live and simulation);
the hidden values h of all four layers (2 x 8 + 2 x 64 = 144) are the state
the policy reads.
"""

from dataclasses import asdict, dataclass

import torch
from torch import nn

from guide_common import paper

ACTION = paper.ACTION_SIZE
ROBOT_OUT = 3
POSE_OUT = 3


@dataclass(frozen=True)
class HppnConfig:
    robot_hidden: int = paper.ROBOT_LSTM_HIDDEN
    human_hidden: int = paper.HUMAN_LSTM_HIDDEN
    layers: int = paper.LSTM_LAYERS
    latent: int = paper.VAE_LATENT

    @property
    def response(self) -> int:
        return paper.FORCE_SIZE + self.latent

    @property
    def hidden_size(self) -> int:
        return self.layers * (self.robot_hidden + self.human_hidden)

    def as_dict(self):
        return asdict(self)


class RobotPart(nn.Module):
    """(B, T, 2) normalised actions -> (B, T, 3) normalised robot motion."""

    def __init__(self, config: HppnConfig):
        super().__init__()
        self.lstm = nn.LSTM(ACTION, config.robot_hidden, config.layers, batch_first=True)
        self.head = nn.Linear(config.robot_hidden, ROBOT_OUT)

    def forward(self, action, state=None):
        out, state = self.lstm(action, state)
        return self.head(out), state


class HumanPart(nn.Module):
    """(B, T, 2 + 18) normalised action and response -> pose (B, T, 3), delta (B, T, 18)."""

    def __init__(self, config: HppnConfig):
        super().__init__()
        self.lstm = nn.LSTM(ACTION + config.response, config.human_hidden, config.layers,
                            batch_first=True)
        self.head = nn.Linear(config.human_hidden, POSE_OUT + config.response)

    def forward(self, action, response, state=None):
        out, state = self.lstm(torch.cat([action, response], dim=-1), state)
        y = self.head(out)
        return y[..., :POSE_OUT], y[..., POSE_OUT:], state


class Normaliser(nn.Module):
    """Per-feature mean and std as buffers, saved with the weights."""

    def __init__(self, size: int):
        super().__init__()
        self.register_buffer('mean', torch.zeros(size))
        self.register_buffer('std', torch.ones(size))

    def fit(self, x):
        x = torch.as_tensor(x, dtype=torch.float32).reshape(-1, self.mean.numel())
        self.mean.copy_(x.mean(0))
        self.std.copy_(x.std(0).clamp_min(1e-6))

    def __call__(self, x):
        return (x - self.mean) / self.std

    def inverse(self, x):
        return x * self.std + self.mean


class HPPN(nn.Module):
    """Both parts and their normalisers. Physical units in, physical units out."""

    def __init__(self, config: HppnConfig = HppnConfig()):
        super().__init__()
        self.config = config
        self.robot = RobotPart(config)
        self.human = HumanPart(config)
        self.norm_action = Normaliser(ACTION)
        self.norm_response = Normaliser(config.response)
        self.norm_motion = Normaliser(ROBOT_OUT)
        self.norm_pose = Normaliser(POSE_OUT)
        self.norm_delta = Normaliser(config.response)

    def sequence(self, action, response, robot_state=None, human_state=None):
        """Teacher-forced pass: (B, T, 2), (B, T, 18) -> motion, pose, next response."""
        a = self.norm_action(action)
        motion, robot_state = self.robot(a, robot_state)
        pose, delta, human_state = self.human(a, self.norm_response(response), human_state)
        next_response = response + self.norm_delta.inverse(delta)
        return (self.norm_motion.inverse(motion), self.norm_pose.inverse(pose), next_response,
                robot_state, human_state)

    def step(self, action, response, state=None):
        """One step at batch B: (B, 2), (B, 18) -> motion (B, 3), pose (B, 3), next response.

        state is (robot (h, c), human (h, c)) or None for a fresh episode.
        """
        robot_state, human_state = state if state is not None else (None, None)
        motion, pose, nxt, robot_state, human_state = self.sequence(
            action[:, None], response[:, None], robot_state, human_state)
        return motion[:, 0], pose[:, 0], nxt[:, 0], (robot_state, human_state)

    @staticmethod
    def hidden_values(state) -> torch.Tensor:
        """Return the 144 values the policy reads: h of robot layers 0, 1, then human 0, 1."""
        (rh, _), (hh, _) = state
        return torch.cat([rh.permute(1, 0, 2).flatten(1), hh.permute(1, 0, 2).flatten(1)], 1)
