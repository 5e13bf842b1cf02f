# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
What a circuit model would cost on a device: circuit executions, shots and wall time.

Counted for ``q_<q>_<L>`` and ``h_<q>_<L>`` (the same circuits; a hybrid's linear layer is
classical), with actor inputs f = 6 and critic inputs f = 8 (state and action):

- One *execution* is one circuit run for one input at ``shots`` shots; the actor's two
  measured qubits come from the same shots, so one execution gives both ``<Z>``.
- Gradients by the parameter-shift rule: every trainable angle sits in exactly one gate
  (a rotation weight, or an encoding ``lambda * x``), and ``d<Z>/d theta = (<Z>(theta +
  pi/2) - <Z>(theta - pi/2)) / 2``: two executions per gate angle and sample. The same
  shifted runs give the derivatives with respect to the lambdas and to the inputs (chain
  rule through ``lambda * x``), so a hybrid's pre-layer needs no more runs.
  Circuit angles: P = 3q (layer 0) + 3Lq (rotations) + fLq (encodings).
- A *DDPG update* (CleanRL's, batch B): the critic update, ``B`` target-actor and ``B``
  target-critic forward runs for the TD target plus ``B (1 + 2 P_critic)`` runs for Q and
  its gradient; the actor update, ``B`` runs of the actor, ``B 2 P_actor`` for its
  Jacobian, ``B`` runs of Q at the actor's action and ``B 2 q L a`` for ``dQ/da`` (each of
  the a action inputs enters q L encoding gates). The critic updates every step from
  ``learning_starts`` on, the actor every ``policy_frequency``-th.
- A *training run*: the updates of :data:`PAPER_SCHEDULE` plus one actor run per acting
  step after ``learning_starts`` (before it actions are uniform random).
- An *evaluation episode*: one actor run per step, at most ``max_episode_steps``.
- Wall time: shots divided by a device's shot rate; queueing, compilation and the
  switching between circuits are left out (they only add).
"""

from dataclasses import dataclass

PAPER_SCHEDULE = {'batch_size': 64, 'steps': 120_000, 'learning_starts': 5_000,
                  'policy_frequency': 2, 'max_episode_steps': 100}
"""The paper's DDPG settings, as the learner's defaults hold them (a test keeps them equal)."""

ACTOR_FEATURES, CRITIC_FEATURES, ACTION_DIM = 6, 8, 2
DEFAULT_SHOTS = 1024
DEFAULT_SHOT_RATE = 4_000
"""Shots per second: a 250 microsecond repetition (IBM's default repetition delay)."""
SECONDS_PER_DAY = 86_400


@dataclass(frozen=True)
class HardwareCost:
    """Circuit executions of each unit of work (shots: times ``shots``)."""

    name: str
    actor_angles: int  # P_actor, parameter-shifted gate angles of the actor circuit
    critic_angles: int  # P_critic
    episode_executions: int  # one evaluation episode of max_episode_steps
    update_executions: int  # one critic update and one actor update
    run_executions: int  # one training run (updates and acting)
    shots: int  # per execution
    shot_rate: float  # shots per second

    def seconds(self, executions: int) -> float:
        """Return the device time of a number of executions at the stated rate."""
        return executions * self.shots / self.shot_rate


def circuit_angles(qubits: int, layers: int, features: int) -> int:
    """Return P = 3q + 3Lq + fLq, the gate angles of one circuit (module docstring)."""
    return 3 * qubits + 3 * layers * qubits + features * layers * qubits


def hardware_cost(name: str, qubits: int, layers: int, *, shots: int = DEFAULT_SHOTS,
                  shot_rate: float = DEFAULT_SHOT_RATE,
                  schedule: dict | None = None) -> HardwareCost:
    """
    Count the executions of a circuit model's evaluation episode, DDPG update and run.

    :param name: ``q_<q>_<L>`` or ``h_<q>_<L>`` (:func:`~qrl_nav.models.zoo.parse_model_name`)
    :param qubits: q
    :param layers: L
    :param shots: shots per execution
    :param shot_rate: device shots per second
    :param schedule: :data:`PAPER_SCHEDULE`'s keys (default: those values)
    :return: the counts
    """
    plan = {**PAPER_SCHEDULE, **(schedule or {})}
    q, batch = qubits, plan['batch_size']
    actor = circuit_angles(q, layers, ACTOR_FEATURES)
    critic = circuit_angles(q, layers, CRITIC_FEATURES)
    critic_update = batch * (2 + 1 + 2 * critic)  # targets; Q and its parameter shifts
    actor_update = batch * (1 + 2 * actor + 1 + 2 * q * layers * ACTION_DIM)
    updating_steps = plan['steps'] - plan['learning_starts']
    run = (updating_steps * critic_update
           + updating_steps // plan['policy_frequency'] * actor_update
           + updating_steps)  # one actor run per acting step
    return HardwareCost(name=name, actor_angles=actor, critic_angles=critic,
                        episode_executions=plan['max_episode_steps'],
                        update_executions=critic_update + actor_update,
                        run_executions=run, shots=shots, shot_rate=shot_rate)


def cost_table(costs: list[HardwareCost]) -> str:
    """
    Format costs as a Markdown table (executions, shots and device time per unit).

    :param costs: from :func:`hardware_cost`
    :return: the table
    """
    if not costs:
        return ''
    first = costs[0]
    lines = [f'{first.shots} shots per execution, {first.shot_rate:,.0f} shots/s',
             '',
             '| model | shifted angles (actor / critic) | episode: runs, shots, time '
             '| DDPG update: runs, shots, time | 120k run: runs, shots, time |',
             '|---|---|---|---|---|']
    for cost in costs:
        cells = []
        for executions in (cost.episode_executions, cost.update_executions,
                           cost.run_executions):
            seconds = cost.seconds(executions)
            time = (f'{seconds:,.0f} s' if seconds < SECONDS_PER_DAY
                    else f'{seconds / SECONDS_PER_DAY:,.0f} days')
            cells.append(f'{executions:,}, {executions * cost.shots:.3g}, {time}')
        lines.append(f'| {cost.name} | {cost.actor_angles} / {cost.critic_angles} | '
                     + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
