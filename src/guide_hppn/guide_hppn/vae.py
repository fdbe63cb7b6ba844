"""The depth VAE: 60 x 80 depth (see depth_preprocess) <-> 16-d latent.

A convolutional encoder/decoder in the style of world-models' VAE. The HPPN
reads the latent mean; sampling is used only while training.
"""

from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn import functional

from guide_common import paper
from guide_hppn.depth_preprocess import HEIGHT, WIDTH


@dataclass(frozen=True)
class VaeConfig:
    latent: int = paper.VAE_LATENT
    """Size of the latent vector."""
    channels: int = 32
    """Channels of the first conv layer (doubling at each of four)."""
    kl_weight: float = 1e-3
    """Weight of the KL term against the per-pixel squared error."""

    def as_dict(self):
        return asdict(self)


class VAE(nn.Module):
    """x (B, 1, 60, 80) in [0, 1] -> mu, logvar (B, latent); z -> x_hat (B, 1, 60, 80)."""

    def __init__(self, config: VaeConfig = VaeConfig()):
        super().__init__()
        self.config = config
        c = config.channels
        self.encoder = nn.Sequential(
            nn.Conv2d(1, c, 4, 2, 1), nn.ReLU(),            # 30 x 40
            nn.Conv2d(c, 2 * c, 4, 2, 1), nn.ReLU(),        # 15 x 20
            nn.Conv2d(2 * c, 4 * c, 3, 2, 1), nn.ReLU(),    # 8 x 10
            nn.Conv2d(4 * c, 4 * c, 3, 2, 1), nn.ReLU(),    # 4 x 5
            nn.Flatten())
        flat = 4 * c * 4 * 5
        self.mu = nn.Linear(flat, config.latent)
        self.logvar = nn.Linear(flat, config.latent)
        self.expand = nn.Linear(config.latent, flat)
        self.decoder = nn.Sequential(
            nn.Unflatten(1, (4 * c, 4, 5)),
            nn.ConvTranspose2d(4 * c, 4 * c, 4, 2, 1), nn.ReLU(),   # 8 x 10
            nn.ConvTranspose2d(4 * c, 2 * c, 4, 2, 1), nn.ReLU(),   # 16 x 20
            nn.ConvTranspose2d(2 * c, c, 4, 2, 1), nn.ReLU(),       # 32 x 40
            nn.ConvTranspose2d(c, 1, 4, 2, 1), nn.Sigmoid())        # 64 x 80

    def encode(self, x):
        h = self.encoder(x)
        return self.mu(h), self.logvar(h).clamp(-10.0, 10.0)

    def decode(self, z):
        out = self.decoder(self.expand(z))
        top = (out.shape[2] - HEIGHT) // 2
        return out[:, :, top:top + HEIGHT, :WIDTH]

    def forward(self, x):
        mu, logvar = self.encode(x)
        z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        return self.decode(z), mu, logvar

    def loss(self, x):
        """Mean squared error per pixel + kl_weight * KL per latent; returns (total, parts)."""
        x_hat, mu, logvar = self(x)
        recon = functional.mse_loss(x_hat, x)
        kl = -0.5 * torch.mean(1 + logvar - mu.pow(2) - logvar.exp())
        return recon + self.config.kl_weight * kl, {'recon': recon.item(), 'kl': kl.item()}


def load_vae(path) -> VAE:
    """Load a VAE from its checkpoint, checked and in eval mode."""
    from guide_hppn.checkpoint import load_model

    return load_model(path, 'vae', VAE, VaeConfig)


@torch.no_grad()
def encode_frames(vae: VAE, frames, batch: int = 512):
    """Latent means of (N, 1, 60, 80) frames (numpy, any float dtype) -> (N, latent) numpy."""
    import numpy as np

    out = []
    for start in range(0, len(frames), batch):
        x = torch.as_tensor(np.asarray(frames[start:start + batch], dtype=np.float32))
        out.append(vae.encode(x)[0].numpy())
    return np.concatenate(out) if out else np.zeros((0, vae.config.latent), np.float32)
