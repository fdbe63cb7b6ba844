"""Shared pieces of the trainers: budgets, early stopping, progress and resuming.

Seeding, devices, batches and step budgets; early stopping on a validation loss;
progress; a resumable state beside the output.

One training loop (fit) serves the VAE and each stage of the HPPN:

- **Budget.** A stage runs at most `steps` Adam steps (an epoch count times the batches
  of an epoch, or a step budget); that cap is the paper's epochs unless told otherwise.
- **Validation and patience.** Every `eval_every` steps (once an epoch by default) the
  stage's loss is measured on validation windows or frames: participants drawn from the
  training ones (data.validation_split), never the held-out ones that score the model.
  EarlyStopping ends the stage after PATIENCE evaluations in a row without the best loss
  falling by MIN_IMPROVEMENT (relative); the weights of the best evaluation are kept.
  Patience 0 (or no validation participant) trains to the cap and keeps the last weights,
  as the paper did. The metrics say what ended each stage: STOP_PATIENCE, STOP_EPOCHS or
  STOP_STEPS, and at which step and epoch.
- **Progress.** On a terminal a tqdm bar over the steps; otherwise one line per evaluation
  (per epoch by default) on stdout: step, epoch, training and validation loss, the best so
  far and the time.
- **Resume.** After every evaluation the trainer writes a Partial, `<out>.partial`: the
  model, the optimiser (and schedule), the torch and batch-order random states, the step,
  the loss histories, the best weights and the patience count. A rerun with the same
  settings continues from it and ends with the same checkpoint as an uninterrupted run (a
  test interrupts, resumes and compares); one of other settings is ignored with a log
  line. It is read with torch.load(weights_only=True) and loaded strictly, and removed
  once the checkpoint is written.
"""

from collections.abc import Callable
from dataclasses import asdict, dataclass, field
import json
import math
import os
import pathlib
import random
import sys
import time

import numpy as np
import torch

DEVICES = ('cpu', 'cuda')
"""The torch devices a trainer may be given."""

PATIENCE = 10
"""Evaluations of the validation loss in a row without an improvement that end a stage
(the VAE's and each HPPN stage's default). At once an epoch, 10 is the usual choice for
Adam on a smooth reconstruction or regression loss: long enough to ride out a noisy
epoch or two, short against the paper's 80-500 epochs."""
MIN_IMPROVEMENT = 1e-3
"""Relative fall of the best validation loss that counts as an improvement (0.1 %)."""
VALIDATION_SHARE = 0.1
"""Share of the training participants set aside as the validation split (at least one,
when at least two train; never a held-out one)."""

STOP_PATIENCE = 'patience'
STOP_EPOCHS = 'epoch cap'
STOP_STEPS = 'step cap'
STOP_REASONS = (STOP_PATIENCE, STOP_EPOCHS, STOP_STEPS)
"""What ended a stage: its validation loss stopped improving, or it ran its budget."""


def say(text: str):
    """Print a log line at once (a trainer's stdout is often a log file)."""
    print(text, flush=True)


def seed_everything(seed: int):
    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def device_of(name: str) -> torch.device:
    if name == 'cuda' and not torch.cuda.is_available():
        raise RuntimeError('device cuda requested but torch sees no CUDA device')
    return torch.device(name)


def batches(n: int, size: int, generator: torch.Generator):
    order = torch.randperm(n, generator=generator)
    for start in range(0, n, size):
        yield order[start:start + size]


def budget(n: int, size: int, epochs: int | None = None, steps: int | None = None):
    """Return (passes, steps) of a run over n items in batches of `size`.

    Either `epochs` passes, or exactly `steps` batches whatever n is (the last pass
    cut short), so an optimisation is as long at any data size.
    """
    per_pass = math.ceil(n / size)
    steps = epochs * per_pass if steps is None else steps
    return math.ceil(steps / per_pass), steps


def progress(iterable, total, desc, enabled=True):
    if not enabled:
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, file=sys.stderr, leave=False)


class EarlyStopping:
    """Patience on a validation loss (lower is better): the one rule every trainer uses.

    update(loss, at) records an evaluation and says whether it is the best so far: a
    loss below best - min_improvement * |best| (the first finite loss always is; NaN
    never). After `patience` evaluations in a row that are not, `stop` is True.
    patience 0 never stops.
    """

    def __init__(self, patience: int = PATIENCE, min_improvement: float = MIN_IMPROVEMENT):
        if patience < 0 or not min_improvement >= 0:
            raise ValueError('patience and min_improvement must be 0 or more')
        self.patience = patience
        self.min_improvement = min_improvement
        self.best = math.inf
        self.best_at = None
        self.waited = 0

    def update(self, loss: float, at) -> bool:
        improved = bool(loss < self.best - self.min_improvement * abs(self.best)) \
            if math.isfinite(self.best) else bool(math.isfinite(loss))
        if improved:
            self.best, self.best_at, self.waited = float(loss), at, 0
        else:
            self.waited += 1
        return improved

    @property
    def stop(self) -> bool:
        return self.patience > 0 and self.waited >= self.patience

    def state_dict(self) -> dict:
        return {'best': self.best, 'best_at': self.best_at, 'waited': self.waited}

    def load_state_dict(self, state: dict):
        self.best, self.best_at, self.waited = state['best'], state['best_at'], state['waited']


class Batches:
    """The batches of a `steps` budget over n items, epoch after epoch, resumable at any step.

    Each epoch's order is one torch.randperm from `generator`, as batches() draws it. The
    state (the step, the generator now and at the start of the current epoch) is enough to
    go on from any step with the same batches.
    """

    def __init__(self, n: int, size: int, steps: int, generator: torch.Generator):
        self.n, self.size, self.steps, self.gen = n, size, steps, generator
        self.per_epoch = math.ceil(n / size)
        self.step = 0
        self._epoch_state = generator.get_state()
        self._order = None

    def __iter__(self):
        while self.step < self.steps:
            at = self.step % self.per_epoch
            if at == 0:
                self._epoch_state = self.gen.get_state()
                self._order = torch.randperm(self.n, generator=self.gen)
            elif self._order is None:  # resumed inside an epoch: draw its order again
                self.gen.set_state(self._epoch_state)
                self._order = torch.randperm(self.n, generator=self.gen)
            self.step += 1  # counted before the caller takes the step: steps done once taken
            yield self._order[at * self.size:(at + 1) * self.size]

    @property
    def epoch_ends(self) -> bool:
        """Whether the last step taken ended an epoch (or the budget)."""
        return self.step % self.per_epoch == 0 or self.step == self.steps

    def state_dict(self) -> dict:
        return {'step': self.step, 'generator': self.gen.get_state(),
                'epoch_generator': self._epoch_state}

    def load_state_dict(self, state: dict):
        self.step = state['step']
        self.gen.set_state(state['generator'])
        self._epoch_state = state['epoch_generator']
        self._order = None


def validation_loss(loss_of_chunk, n: int, chunk: int, seed: int) -> float:
    """Mean of loss_of_chunk(slice) over n items in chunks, weighted by size, no gradient.

    Torch's random state is forked and seeded, so a loss that samples (the VAE's) draws
    the same noise at every evaluation and training draws what it would have without it.
    """
    total = 0.0
    with torch.no_grad(), torch.random.fork_rng(devices=range(torch.cuda.device_count())):
        torch.manual_seed(seed)
        for start in range(0, n, chunk):
            part = slice(start, min(start + chunk, n))
            total += float(loss_of_chunk(part)) * (part.stop - part.start)
    return total / n


@dataclass
class Stage:
    """One optimisation with its budget, validation and what ends it (fit runs it)."""

    name: str
    """What the progress and the log lines call it ('vae', 'hppn robot', ...)."""
    module: torch.nn.Module
    """What is trained: its weights are kept at the best evaluation."""
    optimizer: torch.optim.Optimizer
    loss: Callable
    """loss(batch indices) -> the scalar training loss."""
    n: int
    """Items (frames, windows) per epoch."""
    batch: int
    steps: int
    """The cap: the most Adam steps."""
    cap: str
    """What the cap is called when it ends the stage (STOP_EPOCHS or STOP_STEPS)."""
    validation: Callable | None = None
    """validation() -> the validation loss (None: no validation participant)."""
    eval_every: int = 0
    """Steps between evaluations (0: once an epoch)."""
    patience: int = PATIENCE
    scheduler: object = None
    clip: float | None = None
    """Gradient norm clip of module's parameters (None: none)."""


@dataclass
class Run:
    """What a trainer's stages share: the batch-order generator, the Partial, the output."""

    generator: torch.Generator
    partial: 'Partial | None' = None
    extra: Callable = dict
    """extra() -> what the trainer adds to each saved state (finished stages, ...)."""
    show_progress: bool = True
    say: Callable = say
    stop_after: int | None = None
    """Raise Interrupted after this many evaluations in all (tests of resuming)."""
    evaluations: int = 0
    """Evaluations saved so far, in all stages (a resumed run starts at its state's)."""
    started: float = field(default_factory=time.perf_counter)


def evaluations_of(saved: dict | None) -> int:
    """Return the evaluations a saved state had done (0 without one), for Run."""
    return saved['evaluations'] if saved is not None else 0


class Interrupted(RuntimeError):
    """A run stopped by Run.stop_after, its Partial written (what a kill would leave)."""


def fit(stage: Stage, run: Run, resume: dict | None = None) -> dict:
    """Train stage to its cap or its patience; return its histories and what ended it.

    resume: the 'fit' part of a saved state of this stage, to go on from. On return the
    module holds the best evaluation's weights (the last when patience is 0 or there
    is no validation).
    """
    loop = Batches(stage.n, stage.batch, stage.steps, run.generator)
    eval_every = stage.eval_every or loop.per_epoch
    stopper = EarlyStopping(stage.patience if stage.validation else 0)
    hist = {'train_loss': [], 'validation_loss': [], 'validation_step': []}
    best, epoch_sum = None, [0.0, 0]
    if resume is not None:
        best, epoch_sum = _load_fit(resume, stage, loop, stopper, hist)
    bar = _bar(stage, loop, run)
    reason = stage.cap
    for idx in loop:
        epoch_sum[0] += _step(stage, idx) * len(idx)
        epoch_sum[1] += len(idx)
        if loop.epoch_ends:
            hist['train_loss'].append(epoch_sum[0] / epoch_sum[1])
            epoch_sum = [0.0, 0]
        if bar is not None:
            bar.update(1)
        if loop.step % eval_every and loop.step != stage.steps:
            continue
        if stage.validation is not None:
            value = stage.validation()
            hist['validation_loss'].append(value)
            hist['validation_step'].append(loop.step)
            if stopper.update(value, loop.step) and stopper.patience:
                best = _copy_state(stage.module)
        _report(stage, loop, hist, stopper, run, bar,
                epoch_sum[0] / epoch_sum[1] if epoch_sum[1] else None)
        if stopper.stop:
            reason = STOP_PATIENCE
            if epoch_sum[1]:
                hist['train_loss'].append(epoch_sum[0] / epoch_sum[1])
            break
        if loop.step < stage.steps:
            _checkpoint(stage, loop, stopper, hist, best, epoch_sum, run)
    if bar is not None:
        bar.close()
    if best is not None:
        stage.module.load_state_dict(best, strict=True)
    return {**hist, 'stop': _stop(stage, loop, stopper, reason)}


def _step(stage, idx) -> float:
    loss = stage.loss(idx)
    stage.optimizer.zero_grad()
    loss.backward()
    if stage.clip is not None:
        torch.nn.utils.clip_grad_norm_(stage.module.parameters(), stage.clip)
    stage.optimizer.step()
    if stage.scheduler is not None:
        stage.scheduler.step()
    return loss.item()


def _stop(stage, loop, stopper, reason) -> dict:
    """Return what ended a stage, at which step and epoch, and its best evaluation."""
    return {'reason': reason, 'step': loop.step, 'epoch': round(loop.step / loop.per_epoch, 2),
            'cap_steps': stage.steps, 'patience': stopper.patience,
            'best_step': stopper.best_at,
            'best_validation_loss': stopper.best if stopper.best_at is not None else None}


def describe_stop(stop: dict) -> str:
    """'patience at epoch 23 (best at 13)', 'epoch cap at epoch 60', 'step cap at step 1000'."""
    per_epoch = stop['step'] / stop['epoch'] if stop['epoch'] else 1
    where = (f'step {stop["step"]}' if stop['reason'] == STOP_STEPS
             else f'epoch {stop["epoch"]:g}')
    best = ''
    if stop['best_step'] is not None and stop['patience']:
        best_at = (f'step {stop["best_step"]}' if stop['reason'] == STOP_STEPS
                   else f'epoch {round(stop["best_step"] / per_epoch, 2):g}')
        best = f', best at {best_at}'
    return f'{stop["reason"]} at {where}{best}'


def _copy_state(module) -> dict:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def _checkpoint(stage, loop, stopper, hist, best, epoch_sum, run):
    run.evaluations += 1
    if run.partial is not None:
        state = {'fit': {'loop': loop.state_dict(), 'stopper': stopper.state_dict(),
                         'history': hist, 'best': best, 'epoch_sum': list(epoch_sum),
                         'module': stage.module.state_dict(),
                         'optimizer': stage.optimizer.state_dict(),
                         'scheduler': (stage.scheduler.state_dict()
                                       if stage.scheduler is not None else None),
                         'torch_rng': torch.get_rng_state(),
                         'cuda_rng': (torch.cuda.get_rng_state_all()
                                      if torch.cuda.is_available() else [])},
                 'evaluations': run.evaluations, **run.extra()}
        run.partial.save(state)
    if run.stop_after is not None and run.evaluations >= run.stop_after:
        raise Interrupted(f'stopped after {run.evaluations} evaluations')


def _load_fit(state, stage, loop, stopper, hist):
    stage.module.load_state_dict(state['module'], strict=True)
    stage.optimizer.load_state_dict(state['optimizer'])
    if stage.scheduler is not None:
        stage.scheduler.load_state_dict(state['scheduler'])
    loop.load_state_dict(state['loop'])
    stopper.load_state_dict(state['stopper'])
    for key in hist:
        hist[key] = list(state['history'][key])
    torch.set_rng_state(state['torch_rng'])
    if state['cuda_rng'] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state['cuda_rng'])
    return state['best'], list(state['epoch_sum'])


def _bar(stage, loop, run):
    if not (run.show_progress and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=stage.steps, initial=loop.step, desc=stage.name, unit='step',
                file=sys.stderr, leave=False)


def _report(stage, loop, hist, stopper, run, bar, running=None):
    """Show the figures on the tqdm bar on a terminal, else say one log line.

    loss: the mean training loss of the epoch so far (running), or of the one just ended.
    """
    train = running if running is not None else (
        hist['train_loss'][-1] if hist['train_loss'] else float('nan'))
    figures = {'loss': f'{train:.5f}'}
    if hist['validation_loss']:
        figures.update(validation=f'{hist["validation_loss"][-1]:.5f}',
                       best=f'{stopper.best:.5f} (step {stopper.best_at})')
    if bar is not None:
        bar.set_postfix(figures, refresh=False)
        return
    text = ', '.join(f'{k} {v}' for k, v in figures.items())
    run.say(f'{stage.name}: step {loop.step}/{stage.steps} (epoch '
            f'{loop.step / loop.per_epoch:.2f}): {text}, '
            f'{time.perf_counter() - run.started:.0f} s')


class Partial:
    """A trainer's resumable state beside its output file: `<out>.partial`.

    settings: what must match for a saved state to be continued (the trainer's config
    and its data); a state of other settings, or one that cannot be read, is ignored
    with a log line, and is overwritten by the run that starts over.
    """

    SUFFIX = '.partial'

    def __init__(self, out, settings: dict, say=say):
        self.path = pathlib.Path(str(out) + self.SUFFIX)
        self.settings = json.dumps(settings, sort_keys=True, default=str)
        self.say = say

    def save(self, state: dict):
        tmp = self.path.with_name(self.path.name + '.tmp')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        torch.save({'settings': self.settings, 'state': state}, tmp)
        os.replace(tmp, self.path)

    def load(self) -> dict | None:
        """Return the saved state when there is one of these settings, else None."""
        if not self.path.exists():
            return None
        try:
            saved = torch.load(self.path, map_location='cpu', weights_only=True)
            settings = saved['settings']
            state = saved['state']
        except Exception as err:  # a file cut short by a kill, or not ours
            self.say(f'ignoring {self.path}: not a readable partial state '
                     f'({type(err).__name__}); starting over')
            return None
        if settings != self.settings:
            self.say(f'ignoring {self.path}: it was written with other settings '
                     f'({_differences(json.loads(settings), json.loads(self.settings))}); '
                     'starting over')
            return None
        self.say(f'resuming from {self.path} (after {state["evaluations"]} evaluations)')
        return state

    def remove(self):
        self.path.unlink(missing_ok=True)


def _differences(old: dict, new: dict) -> str:
    keys = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
    return ', '.join(f'{k} {old.get(k)!r} now {new.get(k)!r}' for k in keys[:4])


def settings_of(config, skip=('show_progress', 'resume', 'out', 'teacher_forced_out')) -> dict:
    """Return a trainer config's fields that decide its result (for a Partial)."""
    return {k: v for k, v in asdict(config).items() if k not in skip}
