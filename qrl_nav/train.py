# SPDX-License-Identifier: Apache-2.0
"""In-process training and evaluation: `qrl-nav train`, `evaluate`, `plot`, `policies`.

A run directory holds:

| file | what |
|---|---|
| `config.yaml` | the TrainConfig of the run (with its DDPGConfig) |
| `episodes.csv` | one row per training episode: step, return, steps, success, losses |
| `checkpoint.pt` | everything to resume exactly; written at episode ends every N steps |
| `policies/policy_<step>.pt` | the actor at each checkpoint, to evaluate learning afterwards |
| `policy.pt` | the final actor, loadable by `evaluate --run` and `agent_node` |
| `eval.json` | the final deterministic evaluation |
| `summary.json` | wall time, steps per second, machine |

Checkpoints are taken at episode boundaries, so resuming needs no mid-episode physics
state: the run continues from the last checkpoint as if never stopped.
"""

import argparse
import csv
from dataclasses import asdict, dataclass, field, fields
import json
import os
from pathlib import Path
import platform
import time

import numpy as np
import torch
import yaml

from qrl_nav.checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSION,
    atomic_save,
    load_file,
    load_policy,
    load_weights,
    model_options,
    save_policy,
    shipped_policies,
)
from qrl_nav.ddpg import ACTOR_LOSS_CLIPS, DDPG, DDPGConfig
from qrl_nav.errors import CheckpointError, ConfigError, check_keys
from qrl_nav.models.quantum import ACTOR_OUTPUTS as CIRCUIT_ACTOR_OUTPUTS
from qrl_nav.replay import ReplayBuffer

EPISODE_FIELDS = ('episode', 'global_step', 'return', 'steps', 'success', 'collision',
                  'qf1_loss', 'actor_loss', 'qf1_values', 'wall_s', 'actor_out_of_bounds')
FEATURE_SCALINGS = ('raw', 'pi')


@dataclass
class TrainConfig:
    """One training run; every choice the paper leaves open is a named field."""

    model: str = 'q_8_5'  # zoo name: q_<qubits>_<layers>, h_<qubits>_<layers>, c_<h1>_<h2>
    maze: str = '3x3'  # maze name or YAML path
    seed: int = 1  # seeds torch, numpy and the environment
    steps: int = 120_000  # total environment steps (the paper's budget)
    checkpoint_every: int = 10_000  # steps between checkpoints (taken at episode ends)
    feature_scaling: str = 'raw'  # circuit input: 'raw' features or rescaled to [-pi, pi]
    circuit_actor_output: str = 'linear'  # circuit actor: 'linear' w<Z> or 'tanh' tanh(w<Z>)
    reward_variant: str = 'progress'  # see qrl_nav.reward.RewardConfig
    max_episode_steps: int = 100  # truncation
    eval_episodes: int = 10  # deterministic test episodes at the end
    eval_start_noise_m: float = 0.05  # start position noise of test episodes (std, m)
    eval_start_noise_yaw_rad: float = 0.05  # start yaw noise of test episodes (std, rad)
    eval_seed: int = 1000  # seed of the test episodes' start noise
    threads: int = 1  # torch threads (1 on shared machines: 2 threads can be 300x slower)
    # torch.compile the PyTorch circuit simulator, which runs only where the C kernel cannot
    # be built (no C compiler); the kernel itself needs no warm-up
    compile: bool = False
    ddpg: DDPGConfig = field(default_factory=DDPGConfig)

    def __post_init__(self) -> None:
        if isinstance(self.ddpg, dict):
            self.ddpg = DDPGConfig.from_dict(self.ddpg)
        if self.circuit_actor_output not in CIRCUIT_ACTOR_OUTPUTS:
            raise ConfigError(f'circuit_actor_output: {self.circuit_actor_output!r} is not one '
                              f'of {list(CIRCUIT_ACTOR_OUTPUTS)}')
        if self.feature_scaling not in FEATURE_SCALINGS:
            raise ConfigError(f'feature_scaling: {self.feature_scaling!r} is not one of '
                              f'{list(FEATURE_SCALINGS)}')
        if self.steps < 1 or self.checkpoint_every < 1 or self.max_episode_steps < 1:
            raise ConfigError('steps, checkpoint_every and max_episode_steps must be >= 1')

    @classmethod
    def from_dict(cls, values: dict) -> 'TrainConfig':
        check_keys(values, [f.name for f in fields(cls)], 'config: ')
        return cls(**values)

    @classmethod
    def from_yaml(cls, path: str | Path) -> 'TrainConfig':
        try:
            values = yaml.safe_load(Path(path).read_text()) or {}
        except (OSError, yaml.YAMLError) as error:
            raise ConfigError(f'{path}: cannot read config ({error})') from None
        if not isinstance(values, dict):
            raise ConfigError(f'{path}: expected a mapping of config keys')
        return cls.from_dict(values)

    def to_dict(self) -> dict:
        return asdict(self)


def make_env(config: TrainConfig, evaluation: bool = False):
    """Build the environment of a run (evaluation adds the seeded start-pose noise)."""
    from qrl_nav.reward import RewardConfig
    from sim_node.env import MazeEnv

    noise_m = config.eval_start_noise_m if evaluation else 0.0
    noise_yaw = config.eval_start_noise_yaw_rad if evaluation else 0.0
    return MazeEnv(config.maze, max_steps=config.max_episode_steps,
                   reward=RewardConfig(variant=config.reward_variant),
                   start_noise_m=noise_m, start_noise_yaw_rad=noise_yaw)


def build_learner(config: TrainConfig) -> DDPG:
    from qrl_nav.models.zoo import build_actor_critic

    generator = torch.Generator().manual_seed(config.seed)
    actor, critic = build_actor_critic(config.model, **model_options(config.to_dict()),
                                       generator=generator, compile=config.compile)
    return DDPG(actor, critic, config.ddpg)


class Trainer:
    """A training run in a directory: the env loop, the learner, the log and checkpoints."""

    def __init__(self, config: TrainConfig, out_dir: str | Path) -> None:
        self.config = config
        self.out_dir = Path(out_dir)
        torch.set_num_threads(config.threads)
        torch.manual_seed(config.seed)
        self.env = make_env(config)
        self.learner = build_learner(config)
        self.buffer = ReplayBuffer(config.ddpg.buffer_size)
        self.sample_rng = np.random.default_rng(config.seed)
        self.action_rng = np.random.default_rng(config.seed + 1)
        self.noise_generator = torch.Generator().manual_seed(config.seed + 2)
        self.global_step = 0
        self.episode = 0
        self.wall_s = 0.0
        self.recent = []  # (return, success) of the last episodes, for the progress bar
        self.obs = None
        self.summary_extra = {}  # more summary.json fields (a stacked run names its seeds)

    # --- the loop -------------------------------------------------------------------
    def run(self, progress: bool = True) -> None:
        """Train until `config.steps`, checkpointing at episode ends every N steps."""
        from tqdm import tqdm

        config = self.config
        bar = tqdm(total=config.steps, initial=self.global_step, disable=not progress,
                   unit='step', dynamic_ncols=True, desc=f'{config.model} {config.maze}')
        self.begin()
        try:
            while self.global_step < config.steps:
                self.observe(self._action(self.obs))
                if self.global_step > config.ddpg.learning_starts:
                    batch = self.buffer.sample(config.ddpg.batch_size, self.sample_rng)
                    self.losses.update(self.learner.update(batch))
                bar.update(1)
                if self.end_of_step():
                    bar.set_postfix(**self.progress())
        finally:
            bar.close()
            self.log_file.close()
        self.finish()

    def begin(self) -> None:
        """Open the run directory and its log; reset the env for the first episode."""
        config = self.config
        self.out_dir.mkdir(parents=True, exist_ok=True)
        (self.out_dir / 'config.yaml').write_text(yaml.safe_dump(config.to_dict(),
                                                                sort_keys=False))
        log_fields = _log_fields(self.out_dir / 'episodes.csv')
        self.log_file = open(self.out_dir / 'episodes.csv', 'a', newline='')  # noqa: SIM115
        self.log = csv.DictWriter(self.log_file, fieldnames=log_fields or EPISODE_FIELDS,
                                  extrasaction='ignore')
        if not log_fields:
            self.log.writeheader()
        self.next_checkpoint = (self.global_step // config.checkpoint_every + 1) \
            * config.checkpoint_every
        self.started = time.perf_counter() - self.wall_s
        if self.obs is None:
            self.obs, _ = self.env.reset(seed=config.seed if self.episode == 0 else None)
        self.episode_return, self.episode_steps, self.losses = 0.0, 0, {}
        self.last_step = None

    def observe(self, action: np.ndarray) -> None:
        """Step the env with an action and store the transition (before any update)."""
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        self.buffer.add(self.obs, next_obs, action, reward, terminated)
        self.obs = next_obs
        self.global_step += 1
        self.episode_return += reward
        self.episode_steps += 1
        self.last_step = (terminated, truncated, info)

    def end_of_step(self) -> bool:
        """After the step's update: log and reset at an episode's end; True if it ended."""
        terminated, truncated, info = self.last_step
        if not (terminated or truncated):
            return False
        self.episode += 1
        self.wall_s = time.perf_counter() - self.started
        losses = self.losses
        self.log.writerow({
            'episode': self.episode, 'global_step': self.global_step,
            'return': round(self.episode_return, 4), 'steps': self.episode_steps,
            'success': int(info['success']), 'collision': int(info['collision']),
            'qf1_loss': _fmt(losses.get('losses/qf1_loss')),
            'actor_loss': _fmt(losses.get('losses/actor_loss')),
            'qf1_values': _fmt(losses.get('losses/qf1_values')),
            'wall_s': round(self.wall_s, 2),
            'actor_out_of_bounds': _fmt(losses.get('charts/actor_out_of_bounds'))})
        self.recent = (self.recent + [(self.episode_return, bool(info['success']))])[-20:]
        self.last_return = self.episode_return
        self.episode_return, self.episode_steps = 0.0, 0
        self.obs, _ = self.env.reset()
        if self.global_step >= self.next_checkpoint:
            self.log_file.flush()
            self.save_checkpoint()
            self.next_checkpoint += self.config.checkpoint_every
        return True

    def progress(self) -> dict:
        """Progress-bar fields: the last episode's return and the recent success count."""
        return {'ret': f'{self.last_return:.2f}',
                'success': f'{sum(s for _, s in self.recent)}/{len(self.recent)}'}

    def finish(self) -> None:
        """Write the final checkpoint, the policy and summary.json."""
        config = self.config
        self.wall_s = time.perf_counter() - self.started
        self.save_checkpoint(at_episode_start=self.episode_steps == 0)
        self._save_policy(self.out_dir / 'policy.pt')
        summary = {'model': config.model, 'maze': config.maze, 'seed': config.seed,
                   'steps': self.global_step, 'episodes': self.episode,
                   'wall_s': round(self.wall_s, 1),
                   'steps_per_s': round(self.global_step / max(self.wall_s, 1e-9), 1),
                   'machine': machine_description(), **self.summary_extra}
        (self.out_dir / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')

    def _save_policy(self, path: Path) -> None:
        save_policy(path, self.learner.actor, **model_options(self.config.to_dict()),
                    maze=self.config.maze, seed=self.config.seed, steps=self.global_step,
                    action_low=0.0, action_high=10.0)

    def _action(self, obs: np.ndarray) -> np.ndarray:
        if self.global_step < self.config.ddpg.learning_starts:
            return self.action_rng.uniform(0.0, 10.0, size=2).astype(np.float32)
        action = self.learner.act(torch.as_tensor(obs).unsqueeze(0), self.noise_generator)
        return action.squeeze(0).numpy().astype(np.float32)

    # --- checkpoints ----------------------------------------------------------------
    def save_checkpoint(self, at_episode_start: bool = True) -> None:
        """Everything to resume exactly; taken right after an episode's reset.

        The actor of every checkpoint is also kept as `policies/policy_<step>.pt` (a few KB
        to a few hundred), so a run's learning can be evaluated after the fact.
        """
        (self.out_dir / 'policies').mkdir(exist_ok=True)
        self._save_policy(self.out_dir / 'policies' / f'policy_{self.global_step:06d}.pt')
        atomic_save({
            'format': CHECKPOINT_FORMAT, 'version': FORMAT_VERSION,
            'config': self.config.to_dict(), 'model_name': self.config.model,
            'learner': self.learner.state_dict(), 'buffer': self.buffer.state_dict(),
            'sample_rng': self.sample_rng.bit_generator.state,
            'action_rng': self.action_rng.bit_generator.state,
            'noise_generator': self.noise_generator.get_state(),
            'torch_rng': torch.get_rng_state(),
            'env_rng': self.env.unwrapped.np_random.bit_generator.state,
            'obs': self.obs, 'pose': tuple(self.env.unwrapped.world.pose()),
            'global_step': self.global_step, 'episode': self.episode,
            'wall_s': self.wall_s, 'recent': self.recent,
            'at_episode_start': at_episode_start,
        }, self.out_dir / 'checkpoint.pt')

    @classmethod
    def resume(cls, out_dir: str | Path, steps: int | None = None,
               expect: dict | None = None) -> 'Trainer':
        """Rebuild a run from `out_dir/checkpoint.pt`; `steps` may extend a finished run."""
        out_dir = Path(out_dir)
        state = load_file(out_dir / 'checkpoint.pt', CHECKPOINT_FORMAT)
        # Runs from before ddpg.clip_actions existed trained without it: keep them so.
        state['config'].setdefault('ddpg', {}).setdefault('clip_actions', False)
        config = TrainConfig.from_dict(state['config'])
        for key, wanted in (expect or {}).items():
            # 'ddpg.x' names a DDPGConfig field
            owner, name = (config.ddpg, key[5:]) if key.startswith('ddpg.') else (config, key)
            if wanted is not None and getattr(owner, name) != wanted:
                raise CheckpointError(f'{out_dir}: run has {key}={getattr(owner, name)!r}, '
                                      f'the command asked for {wanted!r}')
        if steps is not None:
            config.steps = steps
        if state['global_step'] >= config.steps:
            raise CheckpointError(f'{out_dir}: run is finished ({state["global_step"]} of '
                                  f'{config.steps} steps); pass --steps N > '
                                  f'{state["global_step"]} to extend it')
        trainer = cls(config, out_dir)
        for name, module in (('actor', trainer.learner.actor), ('qf1', trainer.learner.qf1)):
            load_weights(module, state['learner'][name], str(out_dir / 'checkpoint.pt'))
        trainer.learner.load_state_dict(state['learner'])
        trainer.buffer.load_state_dict(state['buffer'])
        trainer.sample_rng.bit_generator.state = state['sample_rng']
        trainer.action_rng.bit_generator.state = state['action_rng']
        trainer.noise_generator.set_state(state['noise_generator'])
        torch.set_rng_state(state['torch_rng'])
        trainer.global_step, trainer.episode = state['global_step'], state['episode']
        trainer.wall_s, trainer.recent = state['wall_s'], state['recent']
        # The checkpoint was taken right after an episode's reset: put the fresh env in that
        # pose and give it the RNG state it had then, so the run continues identically.
        trainer.env.reset(seed=config.seed, options={'pose': state['pose']})
        trainer.env.unwrapped.np_random.bit_generator.state = state['env_rng']
        trainer.obs = state['obs']
        if not state['at_episode_start']:
            # Only the final checkpoint of a finished run can fall mid-episode; extending
            # such a run starts a new episode (the physics of the old one is not saved).
            trainer.obs, _ = trainer.env.reset()
        _truncate_log(out_dir / 'episodes.csv', trainer.episode)
        return trainer


def _log_fields(path: Path) -> list[str] | None:
    """Return an existing episode log's columns (older runs lack the last ones), or None."""
    if not path.exists():
        return None
    with open(path, newline='') as handle:
        return next(csv.reader(handle), None)


def _truncate_log(path: Path, episodes: int) -> None:
    """Drop episode rows written after the checkpoint (they are about to be re-run)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(''.join(lines[:1 + episodes]))


def _fmt(value: float | None) -> str:
    return '' if value is None else f'{value:.6g}'


def machine_description() -> str:
    return (f'{platform.processor() or platform.machine()}, {os.cpu_count()} cores, '
            f'{platform.system()} {platform.release()}, Python {platform.python_version()}, '
            f'torch {torch.__version__}')


# --- evaluation ---------------------------------------------------------------------
def evaluate_actor(actor: torch.nn.Module, config: TrainConfig, episodes: int,
                   record_paths: bool = False) -> dict:
    """Deterministic actor over `episodes` test episodes with seeded start-pose noise.

    Steps are averaged over successful episodes only (the paper's Table 1); standard
    deviations are population std (ddof = 0). No success gives steps_mean = None.
    """
    torch.set_num_threads(config.threads)
    env = make_env(config, evaluation=True)
    returns, steps, successes, paths = [], [], 0, []
    obs, _ = env.reset(seed=config.eval_seed)
    for _ in range(episodes):
        path = [env.unwrapped.world.pose()[:2]] if record_paths else None
        episode_return, episode_steps, done, info = 0.0, 0, False, {}
        while not done:
            with torch.no_grad():
                action = actor(torch.as_tensor(obs).unsqueeze(0)).squeeze(0).numpy()
            obs, reward, terminated, truncated, info = env.step(np.clip(action, 0.0, 10.0))
            episode_return += reward
            episode_steps += 1
            done = terminated or truncated
            if record_paths:
                path.append(tuple(info['pose'][:2]))
        returns.append(episode_return)
        if info['success']:
            successes += 1
            steps.append(episode_steps)
        paths.append(path)
        obs, _ = env.reset()
    env.close()
    result = {'successes': successes, 'episodes': episodes,
              'reward_mean': round(float(np.mean(returns)), 4),
              'reward_std': round(float(np.std(returns)), 4),
              'steps_mean': round(float(np.mean(steps)), 2) if steps else None,
              'steps_std': round(float(np.std(steps)), 2) if steps else None}
    if record_paths:
        result['paths'] = paths
    return result


# --- commands -----------------------------------------------------------------------
def add_commands(subparsers: argparse._SubParsersAction) -> None:
    train = subparsers.add_parser('train', help='train a DDPG agent in-process')
    train.add_argument('--config', help='experiment YAML (TrainConfig keys); flags override')
    train.add_argument('--model', help='zoo name, e.g. q_8_5, h_4_5, c_256_256')
    train.add_argument('--maze', help='3x3, 4x4, 5x5 or a maze YAML')
    train.add_argument('--seed', type=int)
    train.add_argument('--seeds', type=int, nargs='+', metavar='SEED',
                       help='train these seeds of a circuit model (q_*) in one process, '
                            'networks stacked; runs go to <out>_s<seed> (default out: '
                            'runs/<model>_<maze>)')
    train.add_argument('--steps', type=int, help='total environment steps (default 120000)')
    train.add_argument('--checkpoint-every', type=int)
    train.add_argument('--feature-scaling', choices=FEATURE_SCALINGS)
    train.add_argument('--circuit-actor-output', choices=CIRCUIT_ACTOR_OUTPUTS,
                       help="circuit actor: 'linear' w<Z> (paper) or 'tanh' tanh(w<Z>)")
    train.add_argument('--reward-variant')
    train.add_argument('--learning-starts', type=int)
    train.add_argument('--exploration-noise', type=float)
    train.add_argument('--actor-loss-clip', choices=ACTOR_LOSS_CLIPS,
                       help="the actor loss's treatment of an action outside the bounds "
                            "(default: 'clip' with ddpg.clip_actions, else 'none')")
    train.add_argument('--compile', action='store_true', default=None,
                       help='torch.compile the PyTorch circuit simulator, the fallback where '
                            'the C kernel cannot be built (no C compiler)')
    train.add_argument('--out', help='run directory (default runs/<model>_<maze>_s<seed>)')
    train.add_argument('--resume', metavar='DIR', help='continue the run in DIR')
    train.add_argument('--from-bag', nargs='+', metavar='BAG',
                       help='learn offline from recorded lockstep bags; --steps then counts '
                            'DDPG updates (default 10000)')
    train.add_argument('--no-eval', action='store_true', help='skip the final evaluation')
    train.add_argument('--quiet', action='store_true', help='no progress bar')
    train.set_defaults(func=run_train)

    evaluate = subparsers.add_parser('evaluate', help='test a trained actor deterministically')
    source = evaluate.add_mutually_exclusive_group(required=True)
    source.add_argument('--run', help='run directory (uses its policy.pt)')
    source.add_argument('--policy', help='shipped policy name or policy file')
    evaluate.add_argument('--maze', help='default: the maze the policy was trained on')
    evaluate.add_argument('--episodes', type=int, default=10)
    evaluate.add_argument('--seed', type=int, default=1000, help='seed of the start noise')
    evaluate.add_argument('--json', action='store_true')
    evaluate.add_argument('--plot', metavar='FILE.png', help='draw the test trajectories')
    evaluate.add_argument('--checkpoints', action='store_true',
                          help="with --run: every checkpoint's actor (policies/), written to "
                               'checkpoint_evals.csv in the run')
    evaluate.set_defaults(func=run_evaluate)

    plot = subparsers.add_parser('plot', help='training curves of runs, with t1 and t2')
    plot.add_argument('runs', nargs='+', metavar='DIR')
    plot.add_argument('--out', required=True, metavar='FILE.png')
    plot.add_argument('--window', type=int, default=20, help='smoothing window (episodes)')
    plot.set_defaults(func=run_plot)

    table = subparsers.add_parser('table', help="Table 1 of the paper from runs' eval.json")
    table.add_argument('runs', nargs='+', metavar='DIR')
    table.add_argument('--csv', metavar='FILE.csv', help='also write the table as CSV')
    table.set_defaults(func=run_table)

    policies = subparsers.add_parser('policies', help='list the shipped pretrained policies')
    policies.add_argument('--json', action='store_true')
    policies.set_defaults(func=run_policies)


def _config_from_args(args: argparse.Namespace) -> TrainConfig:
    values = TrainConfig.from_yaml(args.config).to_dict() if args.config else {}
    for key in ('model', 'maze', 'seed', 'steps', 'checkpoint_every', 'feature_scaling',
                'circuit_actor_output', 'reward_variant', 'compile'):
        if getattr(args, key) is not None:
            values[key] = getattr(args, key)
    ddpg = dict(values.get('ddpg', {}))
    for key in ('learning_starts', 'exploration_noise', 'actor_loss_clip'):
        if getattr(args, key) is not None:
            ddpg[key] = getattr(args, key)
    values['ddpg'] = ddpg
    config = TrainConfig.from_dict(values)
    from qrl_nav.models.zoo import parse_model_name
    from sim_node.mazes import load_maze
    parse_model_name(config.model)  # fail before any work on a bad name
    load_maze(config.maze)
    return config


def run_train(args: argparse.Namespace) -> int:
    if args.from_bag:
        return run_train_from_bags(args)
    if args.seeds:
        return run_train_stacked(args)
    if args.resume:
        expect = {key: getattr(args, key) for key in ('model', 'maze', 'seed', 'feature_scaling',
                                                      'circuit_actor_output')}
        expect['ddpg.actor_loss_clip'] = args.actor_loss_clip
        trainer = Trainer.resume(args.resume, steps=args.steps, expect=expect)
        print(f'resuming {args.resume} at step {trainer.global_step}')
    else:
        config = _config_from_args(args)
        out = Path(args.out or f'runs/{config.model}_{config.maze}_s{config.seed}')
        if (out / 'checkpoint.pt').exists():
            raise CheckpointError(f'{out} already holds a run; use --resume {out} or '
                                  f'another --out')
        trainer = Trainer(config, out)
    trainer.run(progress=not args.quiet)
    out = trainer.out_dir
    print(f'trained {trainer.global_step} steps in {trainer.wall_s:.0f} s -> {out}')
    if not args.no_eval:
        _final_evaluation(trainer.out_dir, trainer.config)
    return 0


def _final_evaluation(out: Path, config: TrainConfig) -> None:
    """Test a finished run's policy.pt, write its eval.json and print the result."""
    actor, _ = load_policy(str(out))
    result = evaluate_actor(actor, config, config.eval_episodes)
    (out / 'eval.json').write_text(json.dumps(result, indent=2) + '\n')
    print(json.dumps({'run': str(out), **result}))


def run_train_stacked(args: argparse.Namespace) -> int:
    from qrl_nav.stacked_train import StackedTrainer, seed_dirs

    for flag in ('seed', 'resume'):
        if getattr(args, flag) is not None:
            raise ConfigError(f'--seeds and --{flag} exclude each other (resume a stacked '
                              f'run seed by seed: --resume <out>_s<seed>)')
    config = _config_from_args(args)
    dirs = seed_dirs(args.out or f'runs/{config.model}_{config.maze}', args.seeds)
    for out in dirs:
        if (out / 'checkpoint.pt').exists():
            raise CheckpointError(f'{out} already holds a run; use another --out')
    stacked = StackedTrainer(config, args.seeds, dirs)
    stacked.run(progress=not args.quiet)
    wall_s = stacked.trainers[0].wall_s
    print(f'trained seeds {args.seeds} for {config.steps} steps each in {wall_s:.0f} s -> '
          f'{", ".join(str(d) for d in dirs)}')
    if not args.no_eval:
        for trainer in stacked.trainers:
            _final_evaluation(trainer.out_dir, trainer.config)
    return 0


def run_train_from_bags(args: argparse.Namespace) -> int:
    from qrl_nav.offline import train_from_bags

    if args.steps is None:
        args.steps = 10_000
    config = _config_from_args(args)
    out = Path(args.out or f'runs/{config.model}_from_bags_s{config.seed}')
    summary = train_from_bags(config, args.from_bag, out, progress=not args.quiet,
                              maze=args.maze)
    print(f'{summary["updates"]} updates on {summary["transitions"]} transitions from '
          f'{len(args.from_bag)} bag(s) in {summary["wall_s"]:.0f} s -> {out}')
    if not args.no_eval:
        _final_evaluation(out, config)
    return 0


def evaluation_config(actor: torch.nn.Module, metadata: dict, maze: str | None = None,
                      eval_seed: int | None = None) -> TrainConfig:
    """
    Build the TrainConfig that evaluates a loaded policy as its run's final evaluation did.

    :param actor: from :func:`qrl_nav.checkpoint.load_policy`
    :param metadata: the policy's metadata (model options, training maze)
    :param maze: test maze (default: the training maze, else 3x3)
    :param eval_seed: seed of the test episodes' start noise (default: TrainConfig's)
    :return: the config for :func:`evaluate_actor`
    """
    seed = {} if eval_seed is None else {'eval_seed': eval_seed}
    return TrainConfig(model=actor.model_name, maze=maze or metadata.get('maze', '3x3'),
                       **seed, **model_options(metadata))


CHECKPOINT_EVAL_FIELDS = ('global_step', 'successes', 'episodes', 'reward_mean', 'reward_std',
                          'steps_mean', 'steps_std')


def evaluate_checkpoints(run_dir: str | Path, episodes: int, seed: int,
                         maze: str | None = None) -> list[dict]:
    """
    Evaluate the actor of every checkpoint of a run, as the final evaluation does.

    :param run_dir: training run directory with ``policies/policy_<step>.pt``
    :param episodes: test episodes per checkpoint
    :param seed: seed of the test episodes' start noise
    :param maze: test maze (default: the training maze)
    :return: one row per checkpoint (:data:`CHECKPOINT_EVAL_FIELDS`), also written to
        ``checkpoint_evals.csv`` in the run
    """
    paths = sorted((Path(run_dir) / 'policies').glob('policy_*.pt'))
    if not paths:
        raise ConfigError(f'{run_dir}: no policies/policy_<step>.pt (runs keep them from '
                          f'their first checkpoint on)')
    rows = []
    for path in paths:
        actor, metadata = load_policy(str(path))
        config = evaluation_config(actor, metadata, maze, seed)
        result = evaluate_actor(actor, config, episodes)
        rows.append({'global_step': metadata.get('steps'), **result})
    with open(Path(run_dir) / 'checkpoint_evals.csv', 'w', newline='') as handle:
        writer = csv.DictWriter(handle, CHECKPOINT_EVAL_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    return rows


def run_evaluate(args: argparse.Namespace) -> int:
    if args.checkpoints:
        if not args.run:
            raise ConfigError('--checkpoints needs --run DIR')
        for row in evaluate_checkpoints(args.run, args.episodes, args.seed, args.maze):
            print(json.dumps(row) if args.json else
                  f'step {row["global_step"]:>7}: {row["successes"]}/{row["episodes"]} '
                  f'successes, reward {row["reward_mean"]:.2f}')
        return 0
    actor, metadata = load_policy(args.run or args.policy)
    config = evaluation_config(actor, metadata, args.maze, args.seed)
    maze = config.maze
    result = evaluate_actor(actor, config, args.episodes, record_paths=bool(args.plot))
    paths = result.pop('paths', None)
    if args.plot:
        from sim_node.calibrate import plot_trajectory
        from sim_node.mazes import load_maze
        title = (f'{actor.model_name} on {maze}: {result["successes"]}/{args.episodes}, '
                 f'reward {result["reward_mean"]:.2f}')
        plot_trajectory(load_maze(maze), paths, args.plot, title=title)
    if args.json:
        print(json.dumps({'policy': args.run or args.policy, 'maze': maze, **result}))
    else:
        steps = 'nan' if result['steps_mean'] is None else \
            f'{result["steps_mean"]:.2f} +- {result["steps_std"]:.2f}'
        print(f'{actor.model_name} on {maze}: {result["successes"]}/{result["episodes"]} '
              f'successes, reward {result["reward_mean"]:.2f} +- {result["reward_std"]:.2f}, '
              f'steps {steps}')
    return 0


def read_episodes(run_dir: str | Path) -> dict[str, np.ndarray]:
    path = Path(run_dir) / 'episodes.csv'
    if not path.is_file():
        raise ConfigError(f'{run_dir}: no episodes.csv (not a training run directory)')
    with open(path, newline='') as handle:
        rows = list(csv.DictReader(handle))
    return {key: np.array([float(row[key]) for row in rows])
            for key in ('global_step', 'return', 'success')}


def run_plot(args: argparse.Namespace) -> int:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from qrl_nav.reward import THRESHOLDS

    fig, ax = plt.subplots(figsize=(8, 4.5))
    mazes = set()
    for run_dir in args.runs:
        episodes = read_episodes(run_dir)
        config = TrainConfig.from_yaml(Path(run_dir) / 'config.yaml')
        mazes.add(config.maze)
        window = max(1, min(args.window, len(episodes['return'])))
        smoothed = np.convolve(episodes['return'], np.ones(window) / window, mode='valid')
        ax.plot(episodes['global_step'][window - 1:], smoothed,
                label=f'{config.model} seed {config.seed}')
    for maze in sorted(mazes):
        if maze in THRESHOLDS:
            t1, t2 = THRESHOLDS[maze]
            ax.axhline(t1, color='green', linestyle='--', linewidth=1, label=f't1 {maze} ({t1})')
            ax.axhline(t2, color='red', linestyle='--', linewidth=1, label=f't2 {maze} ({t2})')
    ax.set_xlabel('environment step')
    ax.set_ylabel(f'episode return (mean of {args.window})')
    ax.set_title('training curves, maze ' + ', '.join(sorted(mazes)))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc='lower right')
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f'wrote {args.out}')
    return 0


def table_rows(run_dirs: list[str]) -> list[dict]:
    """Pool the evaluations of runs by (model, maze), as Table 1 pools seeds 1, 2, 3."""
    groups: dict[tuple[str, str], list[dict]] = {}
    for run_dir in run_dirs:
        eval_path = Path(run_dir) / 'eval.json'
        if not eval_path.is_file():
            raise ConfigError(f'{run_dir}: no eval.json (run `qrl-nav train` to the end)')
        config = TrainConfig.from_yaml(Path(run_dir) / 'config.yaml')
        groups.setdefault((config.model, config.maze), []).append(
            {'seed': config.seed, **json.loads(eval_path.read_text())})
    rows = []
    for (model, maze), evals in sorted(groups.items()):
        # Pool episodes: mean and std over all test episodes of all seeds.
        episodes = sum(e['episodes'] for e in evals)
        successes = sum(e['successes'] for e in evals)
        reward_mean = sum(e['reward_mean'] * e['episodes'] for e in evals) / episodes
        reward_var = sum((e['reward_std'] ** 2 + (e['reward_mean'] - reward_mean) ** 2)
                         * e['episodes'] for e in evals) / episodes
        steps = [e for e in evals if e['successes']]
        steps_mean = steps_std = None
        if steps:
            steps_mean = sum(e['steps_mean'] * e['successes'] for e in steps) / successes
            steps_var = sum((e['steps_std'] ** 2 + (e['steps_mean'] - steps_mean) ** 2)
                            * e['successes'] for e in steps) / successes
            steps_std = steps_var ** 0.5
        rows.append({'model': model, 'maze': maze, 'seeds': sorted(e['seed'] for e in evals),
                     'successes': successes, 'episodes': episodes,
                     'reward_mean': reward_mean, 'reward_std': reward_var ** 0.5,
                     'steps_mean': steps_mean, 'steps_std': steps_std})
    return rows


def run_table(args: argparse.Namespace) -> int:
    rows = table_rows(args.runs)
    print('| model | maze | seeds | SR | reward | steps (successful) |')
    print('|---|---|---|---|---|---|')
    for row in rows:
        steps = 'nan' if row['steps_mean'] is None else \
            f'{row["steps_mean"]:.2f} +- {row["steps_std"]:.2f}'
        print(f'| {row["model"]} | {row["maze"]} | {",".join(map(str, row["seeds"]))} | '
              f'{row["successes"]}/{row["episodes"]} | '
              f'{row["reward_mean"]:.2f} +- {row["reward_std"]:.2f} | {steps} |')
    if args.csv:
        with open(args.csv, 'w', newline='') as handle:
            writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows({**row, 'seeds': ' '.join(map(str, row['seeds']))}
                             for row in rows)
    return 0


def run_policies(args: argparse.Namespace) -> int:
    rows = []
    for name in shipped_policies():
        actor, metadata = load_policy(name)
        rows.append({'name': name, 'model': actor.model_name, **metadata})
    if args.json:
        print(json.dumps(rows))
        return 0
    for row in rows:
        extra = ', '.join(f'{k}={v}' for k, v in row.items() if k not in ('name', 'model'))
        print(f'{row["name"]}: {row["model"]} ({extra})')
    if not rows:
        print('no shipped policies')
    return 0
