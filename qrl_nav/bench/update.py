# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
What one DDPG update costs: this project's learner against the same update written plainly.

For classical models the reference is CleanRL's update (:mod:`qrl_nav.bench.cleanrl`: plain
torch, ``torch.optim.Adam``, the Polyak loop) on the same weights and batch; both run with
``policy_frequency=2``, CleanRL's default, and a measurement is a pair of updates (one of
the critic alone, one of critic, actor and targets) over two. For circuit models the
reference is this project's learner on PennyLane ``default.qubit`` (backprop), with
``policy_frequency=1`` as ``qrl-nav bench`` times it. Subjects run interleaved, one
measurement each per round, without garbage collection, and the records hold medians.
:func:`bench_stacked_update` times N networks updated as one stack against one alone.
"""

import statistics
import time

import torch

from qrl_nav.bench.circuits import BATCH, build_backend, no_gc, random_batch
from qrl_nav.bench.cleanrl import Actor, CleanRLDDPG, QNetwork, load_classical
from qrl_nav.learner.ddpg import DDPG, DDPGConfig
from qrl_nav.learner.optim import fused_adam
from qrl_nav.models.stacked import stack_actors, stack_critics
from qrl_nav.models.zoo import build_actor_critic, parse_model_name

CLEANRL_POLICY_FREQUENCY = 2
CLOCKS = {'wall': time.perf_counter, 'cpu': time.thread_time}
"""'cpu': this thread's CPU time, blind to the waits of a machine shared with other work
(torch runs one thread here)."""
_CLOCK = {'now': time.perf_counter}


def _update_ms(learner: object, batch: dict, updates: int) -> float:
    """Return the mean time of ``updates`` consecutive updates (ms)."""
    now = _CLOCK['now']
    start = now()
    for _ in range(updates):
        learner.update(batch)
    return 1e3 * (now() - start) / updates


def _interleaved(subjects: dict, batch: dict, updates: int, repeats: dict) -> dict:
    """Warm every subject up, then time them in turns; return each one's median (ms)."""
    for learner in subjects.values():
        for _ in range(2 * updates):
            learner.update(batch)
    times = {name: [] for name in subjects}
    with no_gc():
        for round_index in range(max(repeats.values())):
            for name, learner in subjects.items():
                if round_index < repeats[name]:
                    times[name].append(_update_ms(learner, batch, updates))
    return {name: round(statistics.median(values), 4) for name, values in times.items()}


def cleanrl_learner(actor: torch.nn.Module, critic: torch.nn.Module,
                    config: DDPGConfig) -> CleanRLDDPG:
    """Return CleanRL's learner on copies of a ``c_*`` actor's and critic's weights."""
    hidden = (actor.net[0].out_features, actor.net[2].out_features)
    sizes = {'action_low': float(actor.action_bias[0] - actor.action_scale[0]),
             'action_high': float(actor.action_bias[0] + actor.action_scale[0])}
    obs_dim, action_dim = actor.net[0].in_features, actor.action_bias.numel()
    theirs_actor = Actor(obs_dim, action_dim, hidden, **sizes)
    theirs_critic = QNetwork(obs_dim, action_dim, hidden, **sizes)
    load_classical(theirs_actor, actor)
    load_classical(theirs_critic, critic)
    return CleanRLDDPG(theirs_actor, theirs_critic, learning_rate=config.learning_rate,
                       gamma=config.gamma, tau=config.tau,
                       policy_frequency=config.policy_frequency)


def bench_mlp_update(name: str, repeats: int = 60) -> dict:
    """
    One update of a classical model: this project's learner against CleanRL's.

    :param name: a ``c_*`` model
    :param repeats: measurements of each (a measurement: two updates)
    :return: ``{'model', 'batch', 'policy_frequency', 'update_ms': {'qrl_nav', 'cleanrl'},
        'ratio_vs_cleanrl'}``
    """
    config = DDPGConfig(policy_frequency=CLEANRL_POLICY_FREQUENCY)
    actor, critic = build_actor_critic(name, generator=torch.Generator().manual_seed(0))
    theirs = cleanrl_learner(actor, critic, config)
    ours = DDPG(actor, critic, config)
    medians = _interleaved({'qrl_nav': ours, 'cleanrl': theirs}, random_batch(BATCH),
                           CLEANRL_POLICY_FREQUENCY, {'qrl_nav': repeats, 'cleanrl': repeats})
    return {'model': name, 'batch': BATCH, 'policy_frequency': CLEANRL_POLICY_FREQUENCY,
            'update_ms': medians,
            'ratio_vs_cleanrl': round(medians['cleanrl'] / medians['qrl_nav'], 2)}


def bench_circuit_update(name: str, repeats: int = 40, pennylane_repeats: int = 3) -> dict:
    """
    One update of a circuit or hybrid model: the C kernel against PennyLane default.qubit.

    :param name: a ``q_*`` or ``h_*`` model
    :param repeats: measurements of this project's learner
    :param pennylane_repeats: measurements of default.qubit's (0: skip it)
    :return: ``{'model', 'batch', 'policy_frequency', 'update_ms': {'qrl_nav',
        'default.qubit'}, 'ratio_vs_default_qubit'}``
    """
    config = DDPGConfig(policy_frequency=1)
    subjects = {'qrl_nav': DDPG(*build_backend(name, 'qrl_nav', compile=False), config)}
    counts = {'qrl_nav': repeats}
    if pennylane_repeats:
        subjects['default.qubit'] = DDPG(*build_backend(name, 'default.qubit', compile=False),
                                         config)
        counts['default.qubit'] = pennylane_repeats
    medians = _interleaved(subjects, random_batch(BATCH), 1, counts)
    reference = medians.get('default.qubit')
    return {'model': name, 'batch': BATCH, 'policy_frequency': 1, 'update_ms': medians,
            'ratio_vs_default_qubit': (round(reference / medians['qrl_nav'], 1)
                                       if reference else None)}


def bench_stacked_update(name: str, networks: int = 3, repeats: int = 40) -> dict:
    """
    Per-network cost of one update in a stack of N against one network alone.

    :param name: any model (``c_*``, ``q_*``, ``h_*``)
    :param networks: N
    :param repeats: measurements of each
    :return: ``{'model', 'networks', 'policy_frequency', 'update_ms_single',
        'update_ms_stacked_per_network', 'ratio'}`` (ratio: single over stacked per network)
    """
    classical = parse_model_name(name).family == 'classical'
    frequency = CLEANRL_POLICY_FREQUENCY if classical else 1
    config = DDPGConfig(policy_frequency=frequency)
    pairs = [build_actor_critic(name, generator=torch.Generator().manual_seed(seed))
             for seed in range(networks)]
    single = DDPG(*pairs[0], config)
    stacked = DDPG(stack_actors([a for a, _ in pairs]), stack_critics([c for _, c in pairs]),
                   config)
    batches = [random_batch(BATCH, seed) for seed in range(networks)]
    stacked_batch = {key: torch.stack([b[key] for b in batches]) for key in batches[0]}
    for learner, batch in ((single, batches[0]), (stacked, stacked_batch)):
        for _ in range(2 * frequency):
            learner.update(batch)
    single_ms, stacked_ms = [], []
    with no_gc():
        for _ in range(repeats):
            single_ms.append(_update_ms(single, batches[0], frequency))
            stacked_ms.append(_update_ms(stacked, stacked_batch, frequency) / networks)
    single_median, stacked_median = statistics.median(single_ms), statistics.median(stacked_ms)
    return {'model': name, 'networks': networks, 'policy_frequency': frequency,
            'update_ms_single': round(single_median, 4),
            'update_ms_stacked_per_network': round(stacked_median, 4),
            'ratio': round(single_median / stacked_median, 2)}


def bench_updates(models: tuple[str, ...] = ('c_256_256', 'c_16_16', 'q_8_5'), *,
                  repeats: int = 60, pennylane_repeats: int = 3, stacked: int = 3,
                  threads: int = 1, clock: str = 'wall') -> dict:
    """
    Time the update of every model against its reference, and stacked against single.

    :param models: model names
    :param repeats: measurements of this project's learner (and CleanRL's)
    :param pennylane_repeats: measurements of default.qubit's learner (0: skip it)
    :param stacked: stack size for the stacked measurement (0: skip it)
    :param threads: torch threads
    :param clock: 'wall' or 'cpu' (:data:`CLOCKS`; 'cpu' needs ``threads=1``)
    :return: ``{'threads', 'clock', 'fused_adam', 'models': {name: record},
        'stacked': {name: record}}``
    """
    if clock not in CLOCKS or (clock == 'cpu' and threads != 1):
        raise ValueError(f"clock must be one of {sorted(CLOCKS)} ('cpu' with one thread), "
                         f'got {clock!r} with {threads} threads')
    torch.set_num_threads(threads)
    _CLOCK['now'] = CLOCKS[clock]
    records, stacks = {}, {}
    for name in models:
        if parse_model_name(name).family == 'classical':
            records[name] = bench_mlp_update(name, repeats)
        else:
            records[name] = bench_circuit_update(name, repeats, pennylane_repeats)
        if stacked:
            stacks[name] = bench_stacked_update(name, stacked, repeats)
    return {'threads': torch.get_num_threads(), 'clock': clock,
            'fused_adam': fused_adam() is not None,
            'models': records, 'stacked': stacks}


if __name__ == '__main__':
    import json
    import sys

    print(json.dumps(bench_updates(tuple(sys.argv[2:]) or ('c_256_256', 'c_16_16', 'q_8_5'),
                                   pennylane_repeats=0, clock=sys.argv[1]), indent=1))
