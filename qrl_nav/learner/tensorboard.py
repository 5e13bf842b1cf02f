# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
TensorBoard event files of a training run, under CleanRL's tag names.

``tensorboard --logdir runs/`` then shows every run directory as one run, as CleanRL's
``ddpg_continuous_action.py`` users are used to. The trainer calls :class:`TensorBoardLog`
at each step and at each episode's end; it writes, with the global step as x:

| tag | when | what |
|---|---|---|
| ``charts/episodic_return`` | every episode | the episode's return |
| ``charts/episodic_length`` | every episode | its steps |
| ``charts/success`` | every episode | 1 if it reached the goal, else 0 (not CleanRL's) |
| ``losses/qf1_loss`` | every 100 steps, once learning | the critic's last TD loss |
| ``losses/qf1_values`` | every 100 steps, once learning | its mean Q of the batch |
| ``losses/actor_loss`` | every 100 steps, once learning | the actor's last loss |
| ``charts/actor_out_of_bounds`` | every 100 steps, once learning | actions outside the bounds |
| ``charts/actor_overshoot`` | every 100 steps, once learning | their mean excess (rad/s) |
| ``charts/SPS`` | every 100 steps | environment steps per second of wall time |

The last two (not CleanRL's) are the last actor update's fraction of the batch's action
components outside the wheel bounds and their mean distance outside (0 for tanh actors).

Resuming: a run continued from its checkpoint at step S opens the writer with
``purge_step = S + 1``, so TensorBoard (and its ``EventAccumulator``) drops what an
interrupted process wrote after that checkpoint and shows every step once. A fresh run
purges from step 0, hiding event files of an earlier attempt that never checkpointed.
Events are flushed at every checkpoint, so those before it are on disk when it is.

Writing events draws no random numbers and feeds nothing back: the trajectory of a run
is the same with or without them.
"""

from pathlib import Path

from qrl_nav.errors import ConfigError

LOSS_EVERY = 100
"""Steps between loss and SPS scalars (CleanRL's ``global_step % 100 == 0``)."""

LOSS_TAGS = ('losses/qf1_loss', 'losses/qf1_values', 'losses/actor_loss',
             'charts/actor_out_of_bounds', 'charts/actor_overshoot')


class TensorBoardLog:
    """The event files of one run directory, opened at the step a run starts from."""

    def __init__(self, run_dir: str | Path, start_step: int = 0) -> None:
        """
        Open the run's event writer.

        :param run_dir: the run directory (event files go directly into it, as CleanRL's)
        :param start_step: the step the run starts from (its checkpoint's), 0 for a new run
        """
        try:
            from torch.utils.tensorboard import SummaryWriter
        except ImportError:  # torch's writer needs the tensorboard package
            raise ConfigError('training writes TensorBoard events: pip install '
                              '"qrl_nav[train]" (tensorboard, matplotlib)') from None

        purge_step = start_step + 1 if start_step else 0
        self.writer = SummaryWriter(str(run_dir), purge_step=purge_step)

    def step(self, global_step: int, losses: dict, wall_s: float) -> None:
        """
        Log the latest losses and the speed every :data:`LOSS_EVERY` steps.

        :param global_step: environment steps so far
        :param losses: the last update's metrics (``losses/...`` keys), empty before learning
        :param wall_s: the run's wall time so far (s)
        """
        if global_step % LOSS_EVERY:
            return
        for tag in LOSS_TAGS:
            if tag in losses:
                self.writer.add_scalar(tag, losses[tag], global_step)
        self.writer.add_scalar('charts/SPS', int(global_step / max(wall_s, 1e-9)), global_step)

    def episode(self, global_step: int, episodic_return: float, length: int,
                success: bool) -> None:
        """Log one finished episode at the step it ended."""
        self.writer.add_scalar('charts/episodic_return', episodic_return, global_step)
        self.writer.add_scalar('charts/episodic_length', length, global_step)
        self.writer.add_scalar('charts/success', int(success), global_step)

    def flush(self) -> None:
        """Write pending events to disk (before a checkpoint that they precede)."""
        self.writer.flush()

    def close(self) -> None:
        self.writer.close()
