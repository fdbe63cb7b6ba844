"""train_policy: CMA-ES on the HPPN simulator for the paper's linear guidance policy.

`ros2 run guide_policy train_policy --reward g_only --hppn runs/hppn.pt --vae runs/vae.pt
--data bags/sim --out runs/policy_g_only` (the paper: population 32, 16 random 4 m goal
paths per candidate, 100-step cap; converged after 219 generations for G Only and 163
for G + H). Each generation draws 16 goals and 16 recorded episode starts (seeded by the
generation, so a resumed run sees the same ones), and every candidate is scored on those
same 16 pairs: 512 episodes in one batched rollout. The policy written is the mean of the
search distribution, which is less noisy than the best single candidate.

Resume without pickles: each generation's checkpoint holds the fitness of every
candidate so far, and the search distribution is rebuilt by replaying ask/tell with the
same seeded sampler, which gives the same state exactly (a test checks it).
"""

import csv
from dataclasses import asdict, dataclass, field
import math
import pathlib
import sys
import time

import numpy as np
import torch

from guide_common import paper
from guide_common.cli_config import ConfigArguments, Option
from guide_hppn import checkpoint, checks
from guide_hppn.data import load_episodes, participant_ids, split_by_participant
from guide_hppn.vae import encode_frames
from guide_policy import goal_paths, linear_policy, rewards
from guide_policy.policy import LinearGuide, load_policy, save_linear
from guide_policy.simulate import Generations, StartBank

CHECKPOINT = 'policy.pt'
STATE = 'cma_state.pt'
LOG = 'cma_log.csv'
PLOT = 'convergence.png'


@dataclass
class TrainPolicyConfig:
    data: list
    """Folders of session bags (collect, live_session): the recorded episode starts are
    drawn from their training participants."""
    hppn: str
    """HPPN checkpoint (train_hppn): the simulator."""
    vae: str
    """The VAE checkpoint the HPPN was trained with (encodes the recorded starts' depth)."""
    out: str
    """Folder for the policy, the CMA-ES state, its CSV log and the convergence plot."""
    reward: str = 'g_only'
    """'g_only' (time and Fréchet), 'g_plus_h' (adds 30 x SPARC of the person's speed) or
    'g_plus_f' (subtracts 10 x the RMS of the predicted handle force, N; not the paper's)."""
    comfort_weight: float | None = None
    """The comfort term's weight: G + H's per unit SPARC (default the paper's 30), G + F's
    per newton of RMS force (default 10); None: the default. An ablation setting."""
    wheel_min_radps: float = paper.COLLECT_WHEEL_MIN_RADPS
    """Slowest wheel speed the policy maps into, rad/s: that of the data the HPPN was
    trained on (collect --wheel-min-radps); the checkpoint carries it to the controller."""
    wheel_max_radps: float = paper.COLLECT_WHEEL_MAX_RADPS
    """Fastest wheel speed the policy maps into, rad/s (at most the driver's 5)."""
    generations: int = 250
    """Most generations to run (the paper converged after 219 and 163)."""
    population: int = paper.CMA_POPULATION
    """Candidates per generation (at least 2: CMA-ES ranks them)."""
    paths: int = paper.CMA_PATHS_PER_CANDIDATE
    """Goal paths (with recorded starts) each candidate is scored on per generation."""
    sigma: float = 0.1
    """Initial CMA-ES step size, in policy-parameter units (the policy starts at zero)."""
    patience: int = 40
    """Stop when the mean fitness has not improved by min_improvement for this many
    generations (0: never; run all generations)."""
    min_improvement: float = 1.0
    """Improvement of the mean fitness that resets patience, reward units (the rewards are
    ~-50 to -900)."""
    seed: int = 0
    """Seed of the goals, the recorded starts and CMA-ES."""
    held_out: list = field(default_factory=list)
    """Participants never used, e.g. P10 P11 (the evaluation's)."""
    resume: bool = True
    """Continue from out/cma_state.pt when it exists."""
    jobs: int = 2
    """Processes that share a generation's candidates (simulate.Generations); other jobs
    change the fitness only by float32 rounding."""
    show_progress: bool = True
    """Show a progress bar over the generations (on stderr, when that is a terminal)."""
    init: str = ''
    """A linear policy checkpoint whose parameters the search starts from ('': zeros);
    adapt_policy starts from the generic guide."""


REWARDS = tuple(rewards.REWARDS)
CLI = ConfigArguments(TrainPolicyConfig, {
    'data': Option(metavar='FOLDER'), 'held_out': Option(metavar='ID'),
    'out': Option(help=f'Output folder: {CHECKPOINT}, {STATE}, {LOG}, {PLOT}.'),
    'reward': Option(choices=REWARDS), 'show_progress': Option(flag='--no-progress')})


def _sampler(seed):
    rng = np.random.default_rng([seed, 1])
    return lambda lam, n: rng.standard_normal((lam, n))


def initial_params(cfg: TrainPolicyConfig) -> np.ndarray:
    """Return where the search starts: zeros, or the parameters of the cfg.init guide.

    The start must be a linear guide whose wheel range is cfg's (a CheckpointError or a
    ValueError says otherwise).
    """
    if not cfg.init:
        return np.zeros(paper.POLICY_PARAMS)
    guide = load_policy(cfg.init)
    if not isinstance(guide, LinearGuide):
        raise ValueError(f'{cfg.init}: a {type(guide).__name__}, not a linear guide; CMA-ES '
                         'can only start from a linear one')
    if tuple(guide.wheels) != (cfg.wheel_min_radps, cfg.wheel_max_radps):
        raise ValueError(f'{cfg.init} maps into {guide.wheels[0]:g}..{guide.wheels[1]:g} rad/s, '
                         f'not {cfg.wheel_min_radps:g}..{cfg.wheel_max_radps:g}')
    return guide.params.copy()


def _strategy(cfg: TrainPolicyConfig):
    import cma

    return cma.CMAEvolutionStrategy(initial_params(cfg), cfg.sigma, {
        'popsize': cfg.population, 'seed': np.nan, 'randn': _sampler(cfg.seed),
        'verbose': -9, 'maxiter': 10 ** 9, 'tolfun': 0, 'tolfunhist': 0, 'tolx': 0,
        'tolflatfitness': 10 ** 9, 'tolstagnation': 10 ** 9, 'CMA_diagonal': False})


def generation_draw(seed, generation, paths, bank_size):
    """Return the goals (paths, N, 2) and recorded-start indices (paths,) of a generation."""
    rng = np.random.default_rng([seed, 2, generation])
    return goal_paths.random_goal_paths(rng, paths), rng.integers(0, bank_size, paths)


def start_bank(cfg: TrainPolicyConfig, vae, episodes=None):
    if episodes is None:  # the starts need each episode's first depth frame only
        episodes, _ = load_episodes(cfg.data, depth_frames=1)
    train_eps, _ = split_by_participant(episodes, cfg.held_out)
    if not train_eps:
        raise ValueError('no training episodes: every participant is held out')
    latents = [encode_frames(vae, e.depth[:1, None]) for e in train_eps]
    return StartBank.from_episodes(train_eps, latents), train_eps


def train_policy(cfg: TrainPolicyConfig, episodes=None, stop_after=None, pair=None,
                 saved=None) -> dict:
    """Run CMA-ES; return the metrics. stop_after (generations) interrupts it (for tests).

    pair (checks.check_pair of cfg.hppn and cfg.vae) and saved (resume_state(cfg)) are
    what main already read; when None they are read here.
    """
    if cfg.reward not in REWARDS:
        raise ValueError(f'reward must be one of {", ".join(REWARDS)}, not {cfg.reward!r}')
    problem = comfort_weight_problem(cfg.reward, cfg.comfort_weight)
    if problem:
        raise ValueError(f'comfort_weight {problem}')
    wheels = linear_policy.wheel_range(cfg.wheel_min_radps, cfg.wheel_max_radps)
    torch.set_num_threads(1)
    pair = pair or checks.check_pair(cfg.hppn, cfg.vae)
    saved = saved or resume_state(cfg, pair.hppn.sha256)
    bank, train_eps = start_bank(cfg, pair.vae.model, episodes)
    extra = personal_provenance(cfg, pair.hppn.ckpt)
    with Generations(pair.hppn.ckpt, bank, cfg.jobs, wheels=wheels) as run_generation:
        return _search(cfg, run_generation, pair.hppn.ckpt, bank, train_eps, stop_after, saved,
                       extra)


def comfort_weight_problem(reward, weight) -> str:
    """Return what is wrong with a comfort weight for reward ('' if nothing; None: default)."""
    if weight is None:
        return ''
    if reward not in rewards.NEEDS:
        return f'needs a comfort reward ({", ".join(rewards.NEEDS)}), not {reward}'
    if not (weight >= 0 and math.isfinite(weight)):
        return f'must be a finite weight of 0 or more, not {weight}'
    return ''


def resume_state(cfg: TrainPolicyConfig, hppn_sha256: str | None = None):
    """Return the dict of out/cma_state.pt when cfg resumes from one, else None.

    An unreadable state is a CheckpointError; one of another run (another seed, reward,
    start, or another HPPN than hppn_sha256 when given) a ValueError.
    """
    path = pathlib.Path(cfg.out) / STATE
    if not (cfg.resume and path.exists()):
        return None
    saved = checkpoint.load_raw(path, 'cma_state')
    train = saved['config'].get('train', {})
    wheels = (train.get('wheel_min_radps', paper.COLLECT_WHEEL_MIN_RADPS),
              train.get('wheel_max_radps', paper.COLLECT_WHEEL_MAX_RADPS))
    if (train.get('seed'), train.get('reward'), train.get('comfort_weight'), wheels,
            train.get('init', '')) != (cfg.seed, cfg.reward, cfg.comfort_weight,
                                       (cfg.wheel_min_radps, cfg.wheel_max_radps), cfg.init):
        raise ValueError(f'{path} is of another run (seed {train.get("seed")}, reward '
                         f'{train.get("reward")}, comfort weight '
                         f'{train.get("comfort_weight")}, wheels {wheels[0]:g}..'
                         f'{wheels[1]:g} rad/s, start {train.get("init") or "zeros"})')
    data = saved['data']
    if hppn_sha256 is not None and data.get('hppn_sha256') != hppn_sha256:
        raise ValueError(f'{path} is of a search on another HPPN (sha256 '
                         f'{str(data.get("hppn_sha256"))[:12]}), not {cfg.hppn} '
                         f'({hppn_sha256[:12]})')
    if cfg.init and data.get('init_sha256') not in (None, checkpoint.load_raw(
            cfg.init, 'policy')['sha256']):
        raise ValueError(f'{path} is of a search from another {cfg.init} (sha256 '
                         f'{str(data.get("init_sha256"))[:12]})')
    return saved


def _replay(es, saved):
    """Tell es every saved generation's fitness again; return the saved history."""
    if saved is None:
        return []
    fitness = saved['state_dict']['fitness'].numpy()
    for row in fitness:
        es.tell(es.ask(), (-row).tolist())
    return [dict(h, fitness=row.tolist()) for h, row in zip(saved['metrics']['history'], fitness)]


def _search(cfg, run_generation, hppn_ckpt, bank, train_eps, stop_after, saved, extra):
    out = pathlib.Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    es = _strategy(cfg)
    history = _replay(es, saved)
    started = time.perf_counter()
    gens = range(len(history), cfg.generations)
    bar = _progress(gens, cfg)
    stop_reason = 'generations'
    for gen in bar:
        fit = _generation(es, gen, cfg, run_generation, len(bank), history)
        _save(cfg, es, history, hppn_ckpt, bank, train_eps, extra)
        if hasattr(bar, 'set_postfix'):
            bar.set_postfix(best=f'{fit.max():.0f}', mean=f'{fit.mean():.0f}')
        if _converged(history, cfg):
            stop_reason = f'converged: mean fitness within {cfg.min_improvement} for ' \
                          f'{cfg.patience} generations'
            break
        if stop_after is not None and gen + 1 >= stop_after:
            stop_reason = 'interrupted'
            break
    metrics = {'generations': len(history), 'stop': stop_reason,
               'first_mean': history[0]['mean'], 'last_mean': history[-1]['mean'],
               'seconds': time.perf_counter() - started,
               'episodes': len(history) * cfg.population * cfg.paths}
    _write_log(out, history)
    _plot(out / PLOT, history, cfg.reward)
    return metrics


def _generation(es, gen, cfg, run_generation, bank_size, history):
    """Score one generation's candidates, tell es, append its row to history; its fitness."""
    xs = np.array(es.ask())
    goals, starts = generation_draw(cfg.seed, gen, cfg.paths, bank_size)
    fit, scores = run_generation(xs, goals, starts, cfg.reward, weight=cfg.comfort_weight)
    es.tell(list(xs), (-fit).tolist())
    stopped = scores.stopped.reshape(len(xs), -1)
    history.append({'generation': gen, 'best': float(fit.max()), 'mean': float(fit.mean()),
                    'median': float(np.median(fit)), 'sigma': float(es.sigma),
                    'stopped_share': float(stopped.mean()),
                    'frechet_m': float(scores.frechet_m.mean()),
                    'time_s': float(scores.time_s.mean()),
                    'force_rms_n': float(scores.force_rms_n.mean()), 'fitness': fit.tolist()})
    return fit


def _converged(history, cfg):
    if cfg.patience <= 0 or len(history) <= cfg.patience:
        return False
    means = [h['mean'] for h in history]
    window = np.convolve(means, np.ones(5) / 5, mode='valid') if len(means) >= 5 else means
    best_before = max(window[:-cfg.patience]) if len(window) > cfg.patience else -np.inf
    return max(window[-cfg.patience:]) < best_before + cfg.min_improvement


def _save(cfg, es, history, hppn_ckpt, bank, train_eps, extra):
    out = pathlib.Path(cfg.out)
    mean = np.asarray(es.mean, dtype=np.float64)
    provenance = {'hppn': str(cfg.hppn), 'hppn_sha256': hppn_ckpt['sha256'],
                  'vae': str(cfg.vae), 'reward': cfg.reward, 'generation': len(history),
                  'participants': participant_ids(train_eps), 'held_out': sorted(cfg.held_out),
                  'starts': len(bank), **extra}
    last = {k: v for k, v in history[-1].items() if k != 'fitness'}
    save_linear(out / CHECKPOINT, mean, {'train': asdict(cfg)}, {'last': last}, provenance)
    fitness = torch.tensor([h['fitness'] for h in history], dtype=torch.float64)
    state = torch.nn.Module()
    state.register_buffer('fitness', fitness)
    checkpoint.save(out / STATE, 'cma_state', state, {'train': asdict(cfg)},
                    {'history': [{k: v for k, v in h.items() if k != 'fitness'}
                                 for h in history]}, provenance)


def personal_provenance(cfg: TrainPolicyConfig, hppn_ckpt: dict) -> dict:
    """Return what ties a guide to its start and to a person.

    The start guide (its SHA-256) and, for a personalised HPPN (adapt_hppn), the person,
    their bags and the generic HPPN.
    """
    found = {}
    if cfg.init:
        found.update(init=str(cfg.init), init_sha256=checkpoint.load_raw(cfg.init,
                                                                          'policy')['sha256'])
    data = hppn_ckpt['data']
    if data.get('generic_sha256'):
        found.update(person=data.get('person'), person_bags=data.get('person_bags'),
                     person_bags_sha256=data.get('person_bags_sha256'),
                     generic_hppn=data.get('generic'),
                     generic_hppn_sha256=data['generic_sha256'])
    return found


def _write_log(out, history):
    keys = [k for k in history[0] if k != 'fitness']
    with open(out / LOG, 'w', newline='') as f:
        writer = csv.DictWriter(f, keys)
        writer.writeheader()
        for h in history:
            writer.writerow({k: h[k] for k in keys})


def _plot(path, history, reward):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    gen = [h['generation'] for h in history]
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(gen, [h['best'] for h in history], label='best candidate')
    ax.plot(gen, [h['mean'] for h in history], label='population mean')
    ax.set_xlabel('generation')
    ax.set_ylabel(f'reward ({reward})')
    ax.set_title(f'CMA-ES on the HPPN simulator ({reward})')
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _progress(iterable, cfg):
    if not cfg.show_progress or not sys.stderr.isatty():
        return iterable
    from tqdm import tqdm

    return tqdm(iterable, total=cfg.generations, initial=iterable.start,
                desc=f'cma-es {cfg.reward}', file=sys.stderr)


def main(argv=None):
    """Check the arguments, data and checkpoints, then train; user errors exit 2."""
    p = CLI.parser('train_policy', __doc__,
                   'train_policy --reward g_plus_h --data bags/sim --hppn runs/hppn.pt --vae '
                   'runs/vae.pt --held-out P10 P11 --out runs/policy_g_plus_h')
    a = p.parse_args(argv)
    _check_counts(p, a)
    checks.check_data(p, a.data, a.held_out)
    pair = checks.pair_argument(p, a.hppn, a.vae)
    out = pathlib.Path(a.out)
    if out.exists() and not out.is_dir():
        p.error(f'--out {out} is a file; give a folder')
    cfg = CLI.config(a)
    if cfg.init:
        checks.check_checkpoint(p, '--init', cfg.init, 'policy')
        try:
            initial_params(cfg)
        except (checkpoint.CheckpointError, ValueError) as err:
            p.error(f'--init {err}')
    try:
        saved = resume_state(cfg, pair.hppn.sha256)
    except checkpoint.CheckpointError as err:
        p.error(f'{err}; remove it, or start over with --no-resume')
    except ValueError as err:
        p.error(f'{err}; start over with --no-resume or give another --out')
    m = train_policy(cfg, pair=pair, saved=saved)
    print(f'train_policy: {a.reward}, {m["generations"]} generations ({m["stop"]}), mean '
          f'reward {m["first_mean"]:.1f} -> {m["last_mean"]:.1f}, {m["episodes"]} virtual '
          f'episodes in {m["seconds"]:.0f} s; wrote {a.out}/{CHECKPOINT}')


def _check_counts(p, a):
    checks.check_counts(p, a, at_least_one=('generations', 'paths', 'jobs'),
                        non_negative=('seed',), positive_floats=('sigma',))
    if a.population < 2:
        p.error(f'--population must be at least 2 (CMA-ES ranks candidates), not '
                f'{a.population}')
    if a.patience < 0:
        p.error(f'--patience must be 0 (never stop early) or more, not {a.patience}')
    if not (a.min_improvement >= 0 and math.isfinite(a.min_improvement)):
        p.error(f'--min-improvement must be 0 or more reward units, not {a.min_improvement}')
    try:
        linear_policy.wheel_range(a.wheel_min_radps, a.wheel_max_radps)
    except ValueError as err:
        p.error(f'--wheel-min-radps / --wheel-max-radps: {err}')
    problem = comfort_weight_problem(a.reward, a.comfort_weight)
    if problem:
        p.error(f'--comfort-weight {problem}')


if __name__ == '__main__':
    main()
