"""Checkpoints: weights, config, normalisation, metrics and provenance in one safe file.

A checkpoint is a plain dict saved with torch.save and read back with
torch.load(weights_only=True), so a file cannot run code. A SHA-256 over the
tensors catches a file whose weights were altered after training. build() is
the one strict loader that the torch models (load_model) and the numpy HPPN
(NumpyHppn) both go through: the format version and kind, a config with
exactly the fields of the model's config class and sane values, and weights
with exactly the names, shapes and dtypes of the model built from that
config, all finite, every normaliser std > 0. Anything else is a
CheckpointError that names the file and what is wrong.
"""

import dataclasses
import hashlib
import math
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


WALL_CLOCK_KEYS = ('seconds',)
"""Metrics a trainer returns but a checkpoint does not keep: a wall-clock time would make two
runs of one command on one machine write different files (their logs print it)."""


def save(path, kind: str, model: torch.nn.Module, config: dict, metrics=None, data=None):
    """Write a checkpoint: the same inputs give the same bytes (no wall-clock metrics)."""
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    metrics = {k: v for k, v in (metrics or {}).items() if k not in WALL_CLOCK_KEYS}
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({'format_version': FORMAT_VERSION, 'kind': kind, 'config': dict(config),
                'state_dict': state, 'sha256': tensors_digest(state),
                'metrics': metrics, 'data': data or {}}, path)


def read(path) -> dict:
    """Read a checkpoint file without running code; return its (unchecked) dict."""
    path = pathlib.Path(path)
    if not path.exists():
        raise CheckpointError(f'{path}: no such checkpoint')
    try:
        ckpt = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as err:
        raise CheckpointError(f'{path}: not a readable checkpoint ({type(err).__name__}: '
                              f'{str(err).splitlines()[0] if str(err) else ""})') from None
    return ckpt


def verify(ckpt, kind: str, path='checkpoint') -> dict:
    """Check a checkpoint dict's layout, format version, kind and SHA-256; return it."""
    if not isinstance(ckpt, dict) or not isinstance(ckpt.get('state_dict'), dict):
        raise CheckpointError(f'{path}: not a guide checkpoint')
    if ckpt.get('format_version') != FORMAT_VERSION:
        raise CheckpointError(f'{path}: format version {ckpt.get("format_version")}, '
                              f'expected {FORMAT_VERSION}')
    if ckpt.get('kind') != kind:
        raise CheckpointError(f'{path}: a {ckpt.get("kind")!r} checkpoint, expected {kind!r}')
    for section in ('config', 'metrics', 'data'):
        if not isinstance(ckpt.get(section), dict):
            raise CheckpointError(f'{path}: {section!r} is missing or not a dict')
    bad = [name for name, value in ckpt['state_dict'].items()
           if not isinstance(value, torch.Tensor)]
    if bad:
        raise CheckpointError(f'{path}: state_dict entries that are not tensors: '
                              f'{", ".join(map(str, bad[:5]))}')
    if tensors_digest(ckpt['state_dict']) != ckpt.get('sha256'):
        raise CheckpointError(f'{path}: weights do not match their SHA-256; the file was '
                              'altered or damaged')
    return ckpt


def load_raw(path, kind: str) -> dict:
    """Read and check a checkpoint file of the given kind; return its dict."""
    return verify(read(path), kind, pathlib.Path(path))


def model_config(ckpt: dict, kind: str, config_class, path='checkpoint'):
    """Return config_class built from the stored config, every field known and sane.

    Integer fields must be ints > 0, float fields finite and >= 0; an unknown
    field is refused. A field left out takes the class default, as it did when
    the trainer built the model (the trainers store the config they were given).
    """
    stored = ckpt.get('config', {}).get('model')
    if not isinstance(stored, dict):
        raise CheckpointError(f'{path}: config has no model section describing a {kind}')
    fields = {f.name for f in dataclasses.fields(config_class)}
    unknown = sorted(set(stored) - fields)
    if unknown:
        raise CheckpointError(f'{path}: config does not describe a {kind}: unknown '
                              f'field(s) {", ".join(map(str, unknown))}')
    defaults = config_class()
    for name, value in stored.items():
        default = getattr(defaults, name)
        if isinstance(default, int):
            ok = type(value) is int and value > 0
            want = 'an int > 0'
        elif isinstance(default, float):
            ok = (isinstance(value, (int, float)) and not isinstance(value, bool)
                  and math.isfinite(value) and value >= 0)
            want = 'a finite number >= 0'
        else:
            ok, want = isinstance(value, type(default)), type(default).__name__
        if not ok:
            raise CheckpointError(f'{path}: config {name} = {value!r}, expected {want}')
    try:
        return config_class(**stored)
    except (TypeError, ValueError) as err:
        raise CheckpointError(f'{path}: config does not describe a {kind}: {err}') from None


def check_weights(state: dict, reference: dict, path='checkpoint'):
    """Weights with exactly the reference's names, shapes and dtypes, finite, std > 0."""
    missing = sorted(set(reference) - set(state))
    unexpected = sorted(set(state) - set(reference))
    if missing:
        raise CheckpointError(f'{path}: missing weights: {", ".join(missing[:5])}')
    if unexpected:
        raise CheckpointError(f'{path}: unexpected weights: {", ".join(unexpected[:5])}')
    for name, ref in reference.items():
        tensor = state[name]
        if tuple(tensor.shape) != tuple(ref.shape):
            raise CheckpointError(f'{path}: {name} has shape {tuple(tensor.shape)}, the '
                                  f'config needs {tuple(ref.shape)}')
        if tensor.dtype != ref.dtype:
            raise CheckpointError(f'{path}: {name} is {tensor.dtype}, expected {ref.dtype}')
        if tensor.is_floating_point():
            bad = int((~torch.isfinite(tensor)).sum())
            if bad:
                raise CheckpointError(f'{path}: {name} holds {bad} non-finite values')
            if name.endswith('.std') and bool((tensor <= 0).any()):
                raise CheckpointError(f'{path}: {name} (a normaliser std) has values <= 0')


def build(ckpt: dict, kind: str, model_class, config_class, path='checkpoint',
          verified=False):
    """Return model_class(config) with the checkpoint's weights, after every check.

    The one strict loader: verify() (layout, version, kind, SHA-256),
    model_config() (the config), check_weights() (names, shapes, dtypes,
    finiteness) against the model the config builds, then a strict load.
    verified: ckpt is what load_raw() returned, so verify() is not run again.
    """
    if not verified:
        verify(ckpt, kind, path)
    config = model_config(ckpt, kind, config_class, path)
    try:
        model = model_class(config)
    except Exception as err:
        raise CheckpointError(f'{path}: config does not build a {kind}: {err}') from None
    check_weights(ckpt['state_dict'], model.state_dict(), path)
    return load_into(model, ckpt, path).eval()


def load_model(path, kind: str, model_class, config_class):
    """Build model_class(config_class(**stored config)) and load the checked weights into it."""
    return build(read(path), kind, model_class, config_class, pathlib.Path(path))


def load_into(model: torch.nn.Module, ckpt: dict, path='checkpoint'):
    """Load weights strictly; shape or name mismatches become a CheckpointError."""
    try:
        model.load_state_dict(ckpt['state_dict'], strict=True)
    except RuntimeError as err:
        first = str(err).strip().splitlines()
        raise CheckpointError(f'{path}: weights do not fit the model built from its config: '
                              f'{" ".join(line.strip() for line in first[:3])}') from None
    return model
