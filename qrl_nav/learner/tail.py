# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
The tail-averaged actor: the mean of the actor's weights over a run's last steps.

A DDPG actor's test score swings from one checkpoint to the next (``docs/results/swing``):
the deterministic actor follows a critic that keeps moving, so the final actor is one draw
of a sequence that loses the task for a few thousand steps now and then. The mean of the
actor's weights over the last ``tail_average_steps`` of a run, one snapshot every
:data:`SNAPSHOT_EVERY` steps (stochastic weight averaging's uniform mean, without its
learning-rate schedule), is tested beside the final actor and written as
``policy_tail.pt``:

    w_tail = (1 / K) sum_k w(t_k),   t_k = multiples of SNAPSHOT_EVERY in (T - W, T]

with T the run's last step and W ``tail_average_steps`` (K = W / SNAPSHOT_EVERY snapshots).
Only trainable parameters are averaged; buffers (the action bounds) are the final actor's.

It only reads the weights: no random draw, no write to the learner, so a run trains the
same, bit for bit, with it or without (tested). The paper's protocol tests the final actor,
and that stays the headline; the tail-averaged actor is a second, named column.
"""

import copy

import torch
from torch import nn

SNAPSHOT_EVERY = 1000
"""Steps between the snapshots that enter the mean."""
TAIL_POLICY = 'policy_tail.pt'
"""The averaged actor's file in a run directory (tested into ``eval_tail.json``)."""


class TailAverage:
    """The running sum of an actor's weights at the snapshot steps of a run's tail."""

    def __init__(self, window_steps: int, end_step: int) -> None:
        """
        Average over the window ``(end_step - window_steps, end_step]``.

        :param window_steps: W; 0 switches the average off
        :param end_step: T, the run's last step
        """
        self.window_steps, self.end_step = window_steps, end_step
        self.total: dict[str, torch.Tensor] = {}  # float64 sums, by parameter name
        self.count = 0
        self.first_step: int | None = None
        self.last_step: int | None = None

    def due(self, step: int) -> bool:
        """Whether the actor after this step's update is a snapshot of the mean."""
        return (self.window_steps > 0 and step % SNAPSHOT_EVERY == 0
                and self.end_step - self.window_steps < step <= self.end_step)

    def add(self, actor: nn.Module, step: int) -> None:
        """Add the actor's current weights to the sum (float64, so the order is immaterial)."""
        with torch.no_grad():
            for name, parameter in actor.named_parameters():
                value = parameter.detach().to(torch.float64)
                if name in self.total:
                    self.total[name] += value
                else:
                    self.total[name] = value.clone()
        self.count += 1
        self.first_step = step if self.first_step is None else self.first_step
        self.last_step = step

    def actor(self, final: nn.Module) -> nn.Module:
        """Return a copy of the final actor holding the mean weights."""
        if not self.count:
            raise ValueError('no snapshot in the tail window yet')
        averaged = copy.deepcopy(final)
        with torch.no_grad():
            for name, parameter in averaged.named_parameters():
                parameter.copy_((self.total[name] / self.count).to(parameter.dtype))
        return averaged

    def metadata(self) -> dict:
        """Return what a policy file records of the average."""
        return {'window_steps': self.window_steps, 'snapshot_every': SNAPSHOT_EVERY,
                'snapshots': self.count, 'first_step': self.first_step,
                'last_step': self.last_step}

    def state_dict(self) -> dict:
        return {'window_steps': self.window_steps, 'end_step': self.end_step,
                'total': dict(self.total), 'count': self.count,
                'first_step': self.first_step, 'last_step': self.last_step}

    def load_state_dict(self, state: dict | None) -> None:
        """
        Continue a checkpoint's sum; one of another window (a run extended) starts afresh.

        The sum cannot drop the snapshots that an extended run's new window leaves out, so
        such a run's average holds only the snapshots taken after the resume (its policy's
        metadata says how many).
        """
        if not state or (state['window_steps'], state['end_step']) != \
                (self.window_steps, self.end_step):
            return
        self.total = {name: value.clone() for name, value in state['total'].items()}
        self.count = state['count']
        self.first_step, self.last_step = state['first_step'], state['last_step']
