# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
In-process training (``qrl-nav train``): the environment loop around :class:`Learning`.

Each step, as CleanRL's ``ddpg_continuous_action.py``: act (uniform random wheel speeds
before ``learning_starts``, else the actor's action plus Gaussian noise, clipped), step
the environment, store the transition, and after ``learning_starts`` steps one DDPG
update. Checkpoints are taken right after an episode's reset, so resuming needs no
mid-episode physics state: the run continues from the last checkpoint as if never
stopped.
"""

from pathlib import Path

import numpy as np
import torch

from qrl_nav.errors import CheckpointError
from qrl_nav.learner.config import TrainConfig, make_env
from qrl_nav.learner.run import Learning, RunDir, check_resumable, load_run_config


class Trainer(Learning):
    """A training run in a directory: the environment loop, the learner, the log."""

    def __init__(self, config: TrainConfig, out_dir: str | Path) -> None:
        super().__init__(config, out_dir)
        self.env = make_env(config)
        self.noise_generator = torch.Generator().manual_seed(config.seed + 2)
        self.obs = None
        self.summary_extra: dict = {}  # more summary.json fields (a stacked run names its seeds)
        self.episode_return, self.episode_steps = 0.0, 0
        self.last_step = None

    # --- the loop -------------------------------------------------------------------
    def run(self, progress: bool = True) -> None:
        """Train until ``config.steps``, checkpointing at episode ends every N steps."""
        from tqdm import tqdm

        config = self.config
        # disable=None: tqdm stays quiet where stderr is not a terminal (no \r flood in logs)
        bar = tqdm(total=config.steps, initial=self.global_step,
                   disable=None if progress else True, unit='step', dynamic_ncols=True,
                   desc=f'{config.model} {config.maze}')
        self.begin()
        try:
            while self.global_step < config.steps:
                self.observe(self.action(self.obs))
                if self.learning():
                    self.update()
                bar.update(1)
                if self.end_of_step():
                    bar.set_postfix(**self.progress())
        finally:
            bar.close()
            self.close()
        self.finish()

    def begin(self) -> None:
        """Open the run directory and its log; reset the env for the first episode."""
        super().begin()
        if self.obs is None:
            self.obs, _ = self.env.reset(seed=self.config.seed if self.episode == 0 else None)
        self.episode_return, self.episode_steps, self.losses = 0.0, 0, {}
        self.last_step = None

    def action(self, obs: np.ndarray) -> np.ndarray:
        """Random before ``learning_starts``, else the actor's action with noise, clipped."""
        if self.exploring_randomly():
            space = self.env.action_space
            return self.random_action(space.low, space.high)
        action = self.learner.act(torch.as_tensor(obs).unsqueeze(0), self.noise_generator)
        return action.squeeze(0).numpy().astype(np.float32)

    def observe(self, action: np.ndarray) -> None:
        """Step the env with an action and store the transition (before any update)."""
        next_obs, reward, terminated, truncated, info = self.env.step(action)
        self.store(self.obs, next_obs, action, reward, terminated)
        self.obs = next_obs
        self.episode_return += reward
        self.episode_steps += 1
        self.last_step = (terminated, truncated, info)

    def end_of_step(self) -> bool:
        """After the step's update: log and reset at an episode's end; True if it ended."""
        terminated, truncated, info = self.last_step
        self.step_done()
        if not (terminated or truncated):
            return False
        self.end_episode(self.episode_return, self.episode_steps, info['success'],
                         info['collision'])
        self.episode_return, self.episode_steps = 0.0, 0
        self.obs, _ = self.env.reset()
        if self.checkpoint_due():
            self.save_checkpoint()
        return True

    def finish(self) -> None:
        """Write the final checkpoint, the policy and summary.json."""
        self.save_checkpoint(at_episode_start=self.episode_steps == 0)
        self.write_results()

    def write_results(self) -> None:
        """Write policy.pt and summary.json of the run as trained so far."""
        super().write_results(self.summary_extra)

    # --- checkpoints ----------------------------------------------------------------
    def save_checkpoint(self, at_episode_start: bool = True) -> None:
        """Everything to resume exactly; taken right after an episode's reset."""
        env = self.env.unwrapped
        super().save_checkpoint({
            'noise_generator': self.noise_generator.get_state(),
            'env_rng': env.np_random.bit_generator.state, 'obs': self.obs,
            'pose': tuple(env.world.pose()), 'at_episode_start': at_episode_start})

    @classmethod
    def resume(cls, out_dir: str | Path, steps: int | None = None,
               expect: dict | None = None, finished_ok: bool = False) -> 'Trainer':
        """
        Rebuild a run from ``out_dir/checkpoint.pt``.

        :param out_dir: the run directory
        :param steps: a new step budget (extends a finished run)
        :param expect: ``{key: value}`` the run must have (None values are not checked)
        :param finished_ok: accept a finished run (to evaluate it) instead of refusing it
        :raises CheckpointError: for a missing or mismatched checkpoint, or a finished run
        """
        run = RunDir(out_dir)
        state = run.load_checkpoint()
        config = load_run_config(state)
        check_resumable(config, expect or {}, str(run.checkpoint_path))
        if steps is not None:
            config.steps = steps
        if state['global_step'] >= config.steps and not finished_ok:
            raise CheckpointError(f'{out_dir}: run is finished ({state["global_step"]} of '
                                  f'{config.steps} steps); pass --steps N > '
                                  f'{state["global_step"]} to extend it')
        trainer = cls(config, out_dir)
        trainer.restore(state)
        trainer.noise_generator.set_state(state['noise_generator'])
        # The checkpoint was taken right after an episode's reset: put the fresh env in that
        # pose and give it the RNG state it had then, so the run continues identically.
        trainer.env.reset(seed=config.seed, options={'pose': state['pose']})
        trainer.env.unwrapped.np_random.bit_generator.state = state['env_rng']
        trainer.obs = np.asarray(state['obs'], dtype=np.float32)
        if not state['at_episode_start']:
            # Only the final checkpoint of a finished run can fall mid-episode; extending
            # such a run starts a new episode (the physics of the old one is not saved).
            trainer.obs, _ = trainer.env.reset()
        return trainer
