# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
``qrl-nav train --seeds S1 S2 ...``: several seeds of one model in one process.

Every seed is an ordinary run: its own directory (``<out>_s<seed>``), environment, replay
buffer, random streams, episode log, checkpoints, policy and summary, the same files that
``qrl-nav train --seed S`` writes, so each can be evaluated, plotted, tabled or resumed
alone (``--resume <out>_s<seed>``). What the seeds share is the learner: their actors and
critics, each initialised from its own seed exactly as in a single run, are stacked
(:mod:`qrl_nav.models.stacked`), and one DDPG update trains all of them on a batch stacked
from their own buffers. The networks never mix: a stacked run writes each single run's
episodes and policies bit for bit (tested for circuits, MLPs and hybrids), and costs less
CPU than the separate runs because torch's per-operation overhead, most of an update, is
paid once per step instead of once per seed.

Stacked and single runs are bit-identical (tested), so a stacked seed killed mid-run is
resumed alone (``--resume <out>_s<seed>``) and still continues exactly.
"""

from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from qrl_nav.errors import ConfigError
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import DDPG
from qrl_nav.learner.trainer import Trainer
from qrl_nav.models.stacked import (
    network_optimizer_state,
    network_state,
    stack_actors,
    stack_critics,
)


class StackedLearnerView:
    """
    One network of a stacked learner, as its seed's :class:`Trainer` sees its learner.

    Checkpoints and policies read it through ``state_dict()`` and ``actor``, which give the
    single network in the layout of an unstacked :class:`DDPG`.
    """

    def __init__(self, stacked: DDPG, index: int, template: DDPG) -> None:
        """
        Point at one network of the stack.

        :param stacked: the learner of all seeds
        :param index: this seed's network
        :param template: an unstacked learner of the architecture (shapes and names; its
            actor is loaded with this network's weights on every read of ``actor``)
        """
        self.stacked, self.index, self.template = stacked, index, template

    @property
    def updates(self) -> int:
        return self.stacked.updates

    @property
    def actor(self) -> torch.nn.Module:
        """This network's actor, as a single module (a copy: training goes on in the stack)."""
        self.template.actor.load_state_dict(network_state(self.stacked.actor, self.index,
                                                          self.template.actor))
        return self.template.actor

    def state_dict(self) -> dict:
        """Return this network's share of the learner, in :meth:`DDPG.state_dict`'s layout."""
        stacked, index = self.stacked, self.index
        actor, critic = self.template.actor, self.template.qf1
        return {
            'actor': network_state(stacked.actor, index, actor),
            'qf1': network_state(stacked.qf1, index, critic),
            'actor_target': network_state(stacked.actor_target, index, actor),
            'qf1_target': network_state(stacked.qf1_target, index, critic),
            'actor_optimizer': network_optimizer_state(stacked.actor_optimizer, index, actor),
            'q_optimizer': network_optimizer_state(stacked.q_optimizer, index, critic),
            'updates': stacked.updates,
        }


def seed_dirs(prefix: str | Path, seeds: list[int]) -> list[Path]:
    """Return the run directory of each seed, ``<prefix>_s<seed>``."""
    return [Path(f'{prefix}_s{seed}') for seed in seeds]


class StackedTrainer:
    """Seeds of one configuration trained in lockstep with one stacked learner."""

    def __init__(self, config: TrainConfig, seeds: list[int], out_dirs: list[Path]) -> None:
        """
        Build every seed's run and stack their networks.

        :param config: the configuration (its ``seed`` is replaced by each of ``seeds``)
        :param seeds: two or more distinct seeds
        :param out_dirs: one run directory per seed
        :raises ConfigError: for repeated seeds or a model that does not stack
        """
        if len(set(seeds)) != len(seeds) or len(seeds) != len(out_dirs):
            raise ConfigError(f'--seeds: need distinct seeds, got {seeds}')
        self.config = config
        self.trainers = [Trainer(replace(config, seed=seed), out)
                         for seed, out in zip(seeds, out_dirs, strict=True)]
        singles = [trainer.learner for trainer in self.trainers]
        try:
            actor = stack_actors([learner.actor for learner in singles])
            critic = stack_critics([learner.qf1 for learner in singles])
        except ValueError as error:
            raise ConfigError(f'--seeds: {error}') from None
        self.learner = DDPG(actor, critic, config.ddpg)
        for index, (trainer, single) in enumerate(zip(self.trainers, singles, strict=True)):
            trainer.learner = StackedLearnerView(self.learner, index, single)
            trainer.summary_extra = {'stacked_seeds': list(seeds)}
            trainer.sharing = len(seeds)

    def _actions(self) -> list[np.ndarray]:
        if self.trainers[0].exploring_randomly():
            return [trainer.action(trainer.obs) for trainer in self.trainers]
        obs = torch.stack([torch.as_tensor(t.obs).unsqueeze(0) for t in self.trainers])
        actions = self.learner.act(obs, generators=[t.noise_generator for t in self.trainers])
        return [action.squeeze(0).numpy().astype(np.float32) for action in actions]

    def run(self, progress: bool = True) -> None:
        """Train every seed to ``config.steps``; each checkpoints at its own episode ends."""
        from tqdm import tqdm

        config, trainers = self.config, self.trainers
        seeds = ','.join(str(t.config.seed) for t in trainers)
        # disable=None: tqdm stays quiet where stderr is not a terminal (no \r flood in logs)
        bar = tqdm(total=config.steps, disable=None if progress else True, unit='step',
                   dynamic_ncols=True, desc=f'{config.model} {config.maze} seeds {seeds}')
        for trainer in trainers:
            trainer.begin()
        try:
            while trainers[0].global_step < config.steps:
                for trainer, action in zip(trainers, self._actions(), strict=True):
                    trainer.observe(action)
                if trainers[0].learning():
                    batches = [t.buffer.sample(config.ddpg.batch_size, t.sample_rng)
                               for t in trainers]
                    batch = {key: torch.stack([b[key] for b in batches]) for key in batches[0]}
                    metrics = self.learner.update(batch)
                    for index, trainer in enumerate(trainers):
                        trainer.losses.update({k: v[index] for k, v in metrics.items()})
                bar.update(1)
                ended = [trainer.end_of_step() for trainer in trainers]
                if any(ended):
                    successes = sum(sum(s for _, s in t.recent) for t in trainers)
                    episodes = sum(len(t.recent) for t in trainers)
                    bar.set_postfix(success=f'{successes}/{episodes}')
        finally:
            bar.close()
            for trainer in trainers:
                trainer.close()
        for trainer in trainers:
            trainer.finish()
