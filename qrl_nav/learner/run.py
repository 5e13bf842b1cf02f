# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
A training run: its directory, and the learning state every trainer shares.

A run directory holds:

| file | what |
|---|---|
| `config.yaml` | the TrainConfig of the run (with its DDPGConfig) |
| `episodes.csv` | one row per training episode: step, return, steps, success, losses |
| `checkpoint.pt` | everything to resume exactly; written at episode ends every N steps |
| `policies/policy_<step>.pt` | the actor at each checkpoint, to evaluate learning afterwards |
| `policy.pt` | the final actor, loadable by `evaluate --run` and `agent_node` |
| `policy_tail.pt` | the mean of the actor's weights over the run's tail (:mod:`.tail`) |
| `eval.json` | the final deterministic evaluation |
| `eval_tail.json` | the same evaluation of `policy_tail.pt` |
| `summary.json` | wall time, CPU time, steps per second, machine, source commit |
| `events.out.tfevents.*` | TensorBoard scalars under CleanRL's tags (:mod:`.tensorboard`) |

:class:`RunDir` owns these files; :class:`Learning` owns what a run learns with (DDPG, the
replay buffer, the random streams, the counters) and writes through a :class:`RunDir`.
The in-process trainer (:mod:`qrl_nav.learner.trainer`), the stacked trainer, the topic
trainer (:mod:`qrl_nav.nodes.trainer_node`) and offline training all use the two, so a
run directory means the same whoever wrote it.
"""

import csv
import json
import os
from pathlib import Path
import platform
import subprocess
import time

import numpy as np
import torch
import yaml

from qrl_nav.errors import CheckpointError
from qrl_nav.learner.checkpoint import (
    CHECKPOINT_FORMAT,
    FORMAT_VERSIONS,
    MODEL_OPTIONS,
    atomic_save,
    load_file,
    model_options,
    save_policy,
)
from qrl_nav.learner.config import TrainConfig, build_learner
from qrl_nav.learner.replay import ReplayBuffer
from qrl_nav.learner.tail import TAIL_POLICY, TailAverage
from qrl_nav.learner.tensorboard import TensorBoardLog
from qrl_nav.models.native import cpu_signature

EPISODE_FIELDS = ('episode', 'global_step', 'return', 'steps', 'success', 'collision',
                  'qf1_loss', 'actor_loss', 'qf1_values', 'wall_s', 'actor_out_of_bounds')
# What a resumed run must share with the command that resumes it.
RESUME_KEYS = ('model', 'maze', 'seed', *MODEL_OPTIONS, 'ddpg.actor_loss_clip')
RECENT_EPISODES = 20  # episodes behind the progress figures


def cpu_model(cpuinfo: str | None = None) -> str:
    """
    Return the CPU's model name and its widest vector unit, e.g. 'AMD EPYC (AVX2)'.

    Both belong in a run's record: torch's matrix kernels and the C kernels pick their
    code by the vector unit, so a seed repeats bit for bit only on the same CPU type
    (a q_8_5 run repeated on AVX2 after AVX-512 differed in the 5th digit from step 5,000).

    :param cpuinfo: /proc/cpuinfo's text (None: its model and flags lines, as the C
        kernels' build cache reads them)
    """
    lines = (cpu_signature() if cpuinfo is None else cpuinfo).splitlines()
    fields = dict(line.split(':', 1) for line in lines if ':' in line)
    fields = {key.strip(): value.strip() for key, value in fields.items()}
    flags = fields.get('flags', '').split()
    vector = next((name for flag, name in (('avx512f', 'AVX-512'), ('avx2', 'AVX2'),
                                           ('avx', 'AVX'), ('sse2', 'SSE2'))
                   if flag in flags), None)
    model = fields.get('model name') or platform.processor() or platform.machine()
    return f'{model} ({vector})' if vector else model


def machine_description() -> str:
    """Return the machine a run ran on: CPU, cores, OS, Python and torch versions."""
    return (f'{cpu_model()}, {platform.machine()}, {os.cpu_count()} cores, '
            f'{platform.system()} {platform.release()}, Python {platform.python_version()}, '
            f'torch {torch.__version__}')


def source_commit() -> str | None:
    """Return the git commit of the running code (``+dirty`` if edited), None outside git."""
    package_dir = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(['git', '-C', str(package_dir), 'rev-parse', 'HEAD'],
                                capture_output=True, text=True, timeout=10, check=True)
        status = subprocess.run(['git', '-C', str(package_dir), 'status', '--porcelain',
                                 '--untracked-files=no', '--', '.'],
                                capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return commit.stdout.strip() + ('+dirty' if status.stdout.strip() else '')


def _fmt(value: float | None) -> str:
    return '' if value is None else f'{value:.6g}'


class RunDir:
    """The files of one run directory (see the module docstring)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.checkpoint_path = self.path / 'checkpoint.pt'
        self.log_path = self.path / 'episodes.csv'

    def create(self, config: TrainConfig) -> None:
        """Make the directory and write its ``config.yaml``."""
        self.path.mkdir(parents=True, exist_ok=True)
        (self.path / 'config.yaml').write_text(yaml.safe_dump(config.to_dict(),
                                                             sort_keys=False))

    def open_log(self, episodes: int):
        """
        Open ``episodes.csv`` for appending after its first ``episodes`` rows.

        Rows past them were written after the checkpoint being resumed and are about to be
        run again, so they are dropped.

        :param episodes: episode rows to keep
        :return: (file, csv.DictWriter); the header is written to a new log
        """
        fields = None
        if self.log_path.exists():
            lines = self.log_path.read_text().splitlines(keepends=True)
            self.log_path.write_text(''.join(lines[:1 + episodes]))
            # a run from before a column existed keeps its columns when resumed
            fields = next(csv.reader(lines[:1]), None)
        handle = open(self.log_path, 'a', newline='')  # noqa: SIM115 (closed by the caller)
        writer = csv.DictWriter(handle, fieldnames=fields or EPISODE_FIELDS,
                                extrasaction='ignore')
        if not fields:
            writer.writeheader()
        return handle, writer

    def save_checkpoint(self, payload: dict) -> None:
        atomic_save({'format': CHECKPOINT_FORMAT,
                     'version': FORMAT_VERSIONS[CHECKPOINT_FORMAT], **payload},
                    self.checkpoint_path)

    def load_checkpoint(self) -> dict:
        return load_file(self.checkpoint_path, CHECKPOINT_FORMAT)

    def save_policy(self, actor: torch.nn.Module, metadata: dict,
                    step: int | None = None) -> None:
        """Write ``policy.pt``, or ``policies/policy_<step>.pt`` for a checkpoint's actor."""
        path = self.path / 'policy.pt'
        if step is not None:
            (self.path / 'policies').mkdir(exist_ok=True)
            path = self.path / 'policies' / f'policy_{step:06d}.pt'
        save_policy(path, actor, **metadata)

    def write_summary(self, summary: dict) -> None:
        """Write ``summary.json`` with the machine and the source commit added."""
        from qrl_nav.models.kernel import arithmetic

        summary = {**summary, 'machine': machine_description(), 'commit': source_commit(),
                   **arithmetic()}
        (self.path / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')


def policy_metadata(config: TrainConfig, steps: int, actor: torch.nn.Module,
                    max_range_m: float | None = None) -> dict:
    """
    Return what a policy file records of its run, so it is evaluated as the run was.

    :param config: the run's configuration
    :param steps: environment steps the actor was trained for
    :param actor: the actor, whose ``action_bias +- action_scale`` are the action bounds
    :param max_range_m: the LiDAR range its features were scaled by (None: the
        environment's, :class:`~qrl_nav.mdp.features.FeatureConfig`'s); agent_node reads it
    """
    from qrl_nav.mdp.features import FeatureConfig

    low = float((actor.action_bias - actor.action_scale).min())
    high = float((actor.action_bias + actor.action_scale).max())
    return {**model_options(config.to_dict()), 'maze': config.maze, 'seed': config.seed,
            'steps': steps, 'action_low': low, 'action_high': high,
            'reward_variant': config.reward_variant,
            'max_episode_steps': config.max_episode_steps,
            'eval_start_noise_m': config.eval_start_noise_m,
            'eval_start_noise_yaw_rad': config.eval_start_noise_yaw_rad,
            'max_range_m': FeatureConfig.max_range_m if max_range_m is None else max_range_m}


def check_resumable(saved: TrainConfig, wanted: dict, source: str) -> None:
    """
    Refuse to resume a run whose identity differs from what the command asked for.

    :param saved: the configuration in the checkpoint
    :param wanted: ``{key: value}`` asked for (None: not asked); keys of RESUME_KEYS,
        ``ddpg.<field>`` for a DDPGConfig field
    :param source: the checkpoint, for the message
    :raises CheckpointError: naming the first key that differs
    """
    for key, value in wanted.items():
        owner, name = (saved.ddpg, key[5:]) if key.startswith('ddpg.') else (saved, key)
        if value is not None and getattr(owner, name) != value:
            raise CheckpointError(f'{source}: run has {key}={getattr(owner, name)!r}, the '
                                  f'command asked for {value!r}')


class Learning:
    """
    What a run learns with and how far it got; each trainer is a loop around it.

    The in-process :class:`~qrl_nav.learner.trainer.Trainer` and the topic trainer
    (:class:`~qrl_nav.nodes.trainer_node.TopicTrainer`) subclass it and add where
    transitions come from (an environment, or messages).

    Construction order and random streams are fixed, so a seed gives one run: torch's
    global seed, the networks from their own generator (``build_learner``), replay
    sampling from ``numpy.random.default_rng(seed)`` and the random actions before
    ``learning_starts`` from ``default_rng(seed + 1)``.
    """

    def __init__(self, config: TrainConfig, out_dir: str | Path) -> None:
        self.config = config
        self.run_dir = RunDir(out_dir)
        torch.set_num_threads(config.threads)
        torch.manual_seed(config.seed)
        self.learner = build_learner(config)
        self.buffer = ReplayBuffer(config.ddpg.buffer_size)
        self.tail = TailAverage(config.tail_average_steps, config.steps)
        self.sample_rng = np.random.default_rng(config.seed)
        self.action_rng = np.random.default_rng(config.seed + 1)
        self.global_step = 0
        self.episode = 0
        self.wall_s = 0.0
        self.cpu_s = 0.0  # CPU time of the training process(es), across resumes
        # this run's share of it: a stack's CPU time split evenly among its seeds, so that a
        # stack cut by a stop and resumed seed by seed is not counted once per seed
        self.cpu_share_s = 0.0
        self.sharing = 1  # seeds training in this process (set by StackedTrainer)
        self.recent: list[tuple[float, bool]] = []  # (return, success) of the last episodes
        self.losses: dict = {}
        self.checkpoint_step = 0  # global step of the last checkpoint
        self._started_s: float | None = None
        self._started_cpu_s = 0.0
        self._log = self._log_writer = None
        self.board: TensorBoardLog | None = None

    @property
    def out_dir(self) -> Path:
        return self.run_dir.path

    # -- the loop's pieces ---------------------------------------------------------------

    def begin(self) -> None:
        """Write the config, open the log after the episodes kept, start the wall clock."""
        self.run_dir.create(self.config)
        self._log, self._log_writer = self.run_dir.open_log(self.episode)
        self.board = TensorBoardLog(self.out_dir, start_step=self.global_step)
        self._started_s = time.perf_counter() - self.wall_s
        self._started_cpu_s = time.process_time() - self.cpu_s

    def close(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = self._log_writer = None

    def elapsed_s(self) -> float:
        """Wall time of the run so far, across resumes."""
        return self.wall_s if self._started_s is None else time.perf_counter() - self._started_s

    def _update_clocks(self) -> None:
        self.wall_s = self.elapsed_s()
        if self._started_s is not None:
            cpu_s = time.process_time() - self._started_cpu_s
            self.cpu_share_s += (cpu_s - self.cpu_s) / self.sharing
            self.cpu_s = cpu_s

    def random_action(self, low: np.ndarray, high: np.ndarray) -> np.ndarray:
        """Uniform wheel speeds within the bounds (the actions before ``learning_starts``)."""
        return self.action_rng.uniform(low, high).astype(np.float32)

    def exploring_randomly(self) -> bool:
        return self.global_step < self.config.ddpg.learning_starts

    def store(self, obs: np.ndarray, next_obs: np.ndarray, action: np.ndarray,
              reward: float, terminated: bool) -> None:
        """Put a transition in the replay buffer and count the step."""
        self.buffer.add(obs, next_obs, action, reward, terminated)
        self.global_step += 1

    def learning(self) -> bool:
        """Whether this step trains (CleanRL: after ``learning_starts`` steps)."""
        return self.global_step > self.config.ddpg.learning_starts

    def step_done(self) -> None:
        """After a step and its update: the tail average's snapshot, TensorBoard scalars."""
        if self.tail.due(self.global_step):
            self.tail.add(self.learner.actor, self.global_step)
        self.board.step(self.global_step, self.losses, self.elapsed_s())

    def update(self) -> dict:
        """One DDPG update on a sampled batch; the metrics are kept for the episode log."""
        batch = self.buffer.sample(self.config.ddpg.batch_size, self.sample_rng)
        metrics = self.learner.update(batch)
        self.losses.update(metrics)
        return metrics

    def end_episode(self, episode_return: float, steps: int, success: bool,
                    collision: bool) -> dict:
        """Log an ended episode; return its row."""
        self.episode += 1
        self._update_clocks()
        losses = self.losses
        row = {'episode': self.episode, 'global_step': self.global_step,
               'return': round(episode_return, 4), 'steps': steps,
               'success': int(success), 'collision': int(collision),
               'qf1_loss': _fmt(losses.get('losses/qf1_loss')),
               'actor_loss': _fmt(losses.get('losses/actor_loss')),
               'qf1_values': _fmt(losses.get('losses/qf1_values')),
               'wall_s': round(self.wall_s, 2),
               'actor_out_of_bounds': _fmt(losses.get('charts/actor_out_of_bounds'))}
        self._log_writer.writerow(row)
        self._log.flush()  # a killed run keeps every episode it logged
        self.recent = (self.recent + [(episode_return, bool(success))])[-RECENT_EPISODES:]
        self.board.episode(self.global_step, episode_return, steps, bool(success))
        return row

    def checkpoint_due(self) -> bool:
        """Whether a multiple of ``checkpoint_every`` was passed since the last checkpoint."""
        every = self.config.checkpoint_every
        return self.global_step // every > self.checkpoint_step // every

    def progress(self) -> dict:
        """Progress figures: the last episode's return and the recent success count."""
        last = f'{self.recent[-1][0]:.2f}' if self.recent else '-'
        return {'ret': last, 'success': f'{sum(s for _, s in self.recent)}/{len(self.recent)}'}

    # -- files ---------------------------------------------------------------------------

    def policy_metadata(self) -> dict:
        return policy_metadata(self.config, self.global_step, self.learner.actor)

    def save_checkpoint(self, extra: dict) -> None:
        """
        Write ``checkpoint.pt`` (atomically) and keep the actor as ``policies/``.

        :param extra: the trainer's own state (environment, observation, ...)
        """
        if self._log is not None:
            self._log.flush()
        if self.board is not None:
            self.board.flush()  # the events up to this step are on disk before the checkpoint
        self.run_dir.save_policy(self.learner.actor, self.policy_metadata(), self.global_step)
        self._update_clocks()
        self.run_dir.save_checkpoint({
            'config': self.config.to_dict(), 'model_name': self.config.model,
            'learner': self.learner.state_dict(), 'buffer': self.buffer.state_dict(),
            'sample_rng': self.sample_rng.bit_generator.state,
            'action_rng': self.action_rng.bit_generator.state,
            'torch_rng': torch.get_rng_state(),
            'global_step': self.global_step, 'episode': self.episode,
            'wall_s': self.wall_s, 'cpu_s': self.cpu_s, 'cpu_share_s': self.cpu_share_s,
            'recent': self.recent,
            'tail': self.tail.state_dict(), **extra})
        self.checkpoint_step = self.global_step

    def restore(self, state: dict) -> None:
        """Continue from a checkpoint's state (the config must already match it)."""
        from qrl_nav.learner.checkpoint import load_weights

        source = str(self.run_dir.checkpoint_path)
        for name, module in (('actor', self.learner.actor), ('qf1', self.learner.qf1)):
            load_weights(module, state['learner'][name], source)
        self.learner.load_state_dict(state['learner'])
        self.buffer.load_state_dict(state['buffer'])
        self.sample_rng.bit_generator.state = state['sample_rng']
        self.action_rng.bit_generator.state = state['action_rng']
        torch.set_rng_state(state['torch_rng'])
        self.global_step, self.episode = state['global_step'], state['episode']
        self.wall_s, self.recent = state['wall_s'], list(state['recent'])
        self.cpu_s = state.get('cpu_s', 0.0)  # checkpoints before cpu_s existed: from now
        # before cpu_share_s existed: a stack's time is not known, so all of it (as before)
        self.cpu_share_s = state.get('cpu_share_s', self.cpu_s)
        self.tail.load_state_dict(state.get('tail'))  # before it existed: from now
        self.checkpoint_step = self.global_step

    def write_results(self, summary: dict, policy: bool = True) -> None:
        """
        Write ``policy.pt`` and ``summary.json`` (the caller saved the last checkpoint).

        :param summary: the trainer's own summary fields
        :param policy: write the final actor (an episodes-only runner has none to keep)
        """
        if self.board is not None:
            self.board.close()
            self.board = None
        if policy:
            actor, metadata = self.learner.actor, self.policy_metadata()
            self.run_dir.save_policy(actor, metadata)
            if self.tail.count:
                save_policy(self.out_dir / TAIL_POLICY, self.tail.actor(actor),
                            **metadata, tail_average=self.tail.metadata())
        config = self.config
        self.run_dir.write_summary({
            'model': config.model, 'maze': config.maze, 'seed': config.seed,
            'steps': self.global_step, 'episodes': self.episode,
            'wall_s': round(self.wall_s, 1), 'cpu_s': round(self.cpu_s, 1),
            'cpu_share_s': round(self.cpu_share_s, 1),
            'steps_per_s': round(self.global_step / max(self.wall_s, 1e-9), 1), **summary})


def load_run_config(state: dict) -> TrainConfig:
    """
    Return the TrainConfig of a checkpoint, as the run had it.

    Keys a checkpoint lacks take the value runs had before the key existed, not today's
    default: model options as :data:`~qrl_nav.learner.checkpoint.MODEL_OPTIONS` says
    (:func:`~qrl_nav.learner.checkpoint.load_file` fills them in), and
    ``ddpg.clip_actions`` false.
    """
    values = dict(state['config'])
    values['ddpg'] = {'clip_actions': False, **values.get('ddpg', {})}
    return TrainConfig.from_dict(values)
