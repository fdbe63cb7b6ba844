"""Checkpoints: weights, config, normalisation, metrics and provenance in one safe file.

A checkpoint is a plain dict saved with torch.save and read back with
torch.load(weights_only=True), so a file cannot run code. A SHA-256 over the
tensors catches a file whose weights were altered after training, and the
model is rebuilt from the stored config and loaded strictly, so a checkpoint
of the wrong kind or shape is refused with a clear message.
"""

import hashlib
import pathlib

import torch

FORMAT_VERSION = 1


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used; the message says which file and why."""


def tensors_digest(state_dict) -> str:
    digest = hashlib.sha256()
    for name in sorted(state_dict):
        tensor = state_dict[name].detach().cpu().contiguous()
        digest.update(name.encode())
        digest.update(str(tuple(tensor.shape)).encode())
        digest.update(tensor.numpy().tobytes())
    return digest.hexdigest()


def save(path, kind: str, model: torch.nn.Module, config: dict, metrics=None, data=None):
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({'format_version': FORMAT_VERSION, 'kind': kind, 'config': dict(config),
                'state_dict': state, 'sha256': tensors_digest(state),
                'metrics': metrics or {}, 'data': data or {}}, path)


def load_raw(path, kind: str) -> dict:
    """Read and check a checkpoint file of the given kind; return its dict."""
    path = pathlib.Path(path)
    if not path.exists():
        raise CheckpointError(f'{path}: no such checkpoint')
    try:
        ckpt = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as err:
        raise CheckpointError(f'{path}: not a readable checkpoint ({type(err).__name__}: '
                              f'{str(err).splitlines()[0] if str(err) else ""})') from None
    if not isinstance(ckpt, dict) or 'state_dict' not in ckpt:
        raise CheckpointError(f'{path}: not a guide checkpoint')
    if ckpt.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: format version {ckpt.get("format_version")}, '
                              f'expected {FORMAT_VERSION}')
    if ckpt.get('kind') != kind:
        raise CheckpointError(f'{path}: a {ckpt.get("kind")!r} checkpoint, expected {kind!r}')
    if tensors_digest(ckpt['state_dict']) != ckpt.get('sha256'):
        raise CheckpointError(f'{path}: weights do not match their SHA-256; the file was '
                              'altered or damaged')
    return ckpt


def load_model(path, kind: str, model_class, config_class):
    """Build model_class(config_class(**stored config)) and load the checked weights into it."""
    ckpt = load_raw(path, kind)
    try:
        model = model_class(config_class(**ckpt['config']['model']))
    except (KeyError, TypeError) as err:
        raise CheckpointError(f'{path}: config does not describe a {kind}: {err}') from None
    return load_into(model, ckpt, path).eval()


def load_into(model: torch.nn.Module, ckpt: dict, path='checkpoint'):
    """Load weights strictly; shape or name mismatches become a CheckpointError."""
    try:
        model.load_state_dict(ckpt['state_dict'], strict=True)
    except RuntimeError as err:
        first = str(err).strip().splitlines()
        raise CheckpointError(f'{path}: weights do not fit the model built from its config: '
                              f'{" ".join(line.strip() for line in first[:3])}') from None
    return model
