# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""``qrl-nav bench`` and ``qrl-nav bench-topics``: every benchmark from the command line."""

import argparse
import json
import os
import sys

import torch

from qrl_nav.bench.circuits import (
    BACKENDS,
    DEFAULT_MODELS,
    OWN_METHODS,
    QUICK_MODELS,
    QUICK_REPEATS,
    REPEATS,
    SCALING_LAYERS,
    SCALING_QUBITS,
    _peak_rss_mb,
    bench_model,
    pennylane_available,
    scaling,
)
from qrl_nav.bench.env import env_steps_per_s
from qrl_nav.bench.update import bench_mlp_update, bench_stacked_update
from qrl_nav.models import kernel
from qrl_nav.models.circuit import DEFAULT_METHOD
from qrl_nav.models.zoo import parse_model_name
from qrl_nav.render import plot_scaling

DESCRIPTION = (
    "This project's circuit simulators against PennyLane, side by side: for each model and "
    'backend (qrl_nav, the C kernel; qrl_nav_torch, the torch simulator; PennyLane '
    'default.qubit with backprop and lightning.qubit with the adjoint method) on the same '
    'circuit, weights, batch and thread count, actor and critic forward+backward at batch '
    '64, action selection at batch 1 and one full DDPG update, interleaved, medians; and '
    'the environment steps per second with physics and kinematic drive.')


def markdown(records: list[dict]) -> str:
    """
    Format benchmark records as a Markdown table.

    :param records: results of :func:`bench_model`
    :return: the table
    """
    lines = ['| model | backend | actor fwd+bwd ms | critic fwd+bwd ms | act (batch 1) ms | '
             'DDPG update ms | update vs baseline |', '|---|---|---:|---:|---:|---:|---:|']
    for record in records:
        baseline = 'cleanrl' if 'cleanrl' in record['update_ms'] else 'default.qubit'
        reference = record['update_ms'].get(baseline)
        for backend, update_ms in record['update_ms'].items():
            ratio = f'{reference / update_ms:.1f}x vs {baseline}' if reference else ''
            timings = ' | '.join(f'{record[key][backend]:.2f}' if backend in record[key] else '-'
                                 for key in ('actor_fb_ms', 'critic_fb_ms', 'act_ms'))
            lines.append(f"| {record['model']} | {backend} | {timings} | {update_ms:.2f} | "
                         f'{ratio} |')
    return '\n'.join(lines)


def compare_with_cleanrl(record: dict, repeats: int) -> None:
    """
    Replace a classical model's update timing by ours against CleanRL's, interleaved.

    Both run CleanRL's ``policy_frequency`` 2 (a measurement is a pair of updates), so
    ``update_ms`` then holds ``{'qrl_nav', 'cleanrl'}`` of one run side by side.

    :param record: a classical model's record from :func:`bench_model`
    :param repeats: measurements of each
    """
    comparison = bench_mlp_update(record['model'], repeats)
    record['update_ms'] = comparison['update_ms']
    record['update_policy_frequency'] = comparison['policy_frequency']
    record['ratio_vs_cleanrl'] = comparison['ratio_vs_cleanrl']


def _bench_command(args: argparse.Namespace) -> int:
    torch.set_num_threads(args.threads)
    use_compile = args.compile if args.compile is not None else not args.quick
    models = args.models or (QUICK_MODELS if args.quick else DEFAULT_MODELS)
    for name in models:
        parse_model_name(name)
    # qrl_nav always runs: the JSON's ratio_vs_default_qubit is its ratio
    backends = ('qrl_nav', *[b for b in args.backends if b in OWN_METHODS and b != 'qrl_nav'])
    pennylane = [b for b in args.backends if b not in OWN_METHODS]
    if pennylane and not args.no_pennylane:
        if pennylane_available():
            backends += tuple(pennylane)
        else:
            print('qrl-nav bench: PennyLane is not installed; timing this project only',
                  file=sys.stderr)
    repeats = dict(QUICK_REPEATS if args.quick else REPEATS)
    if args.repeats:
        for backend in OWN_METHODS:
            repeats[backend] = args.repeats

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    if not kernel.available(torch.float32):
        log("qrl-nav bench: the circuit kernel is unavailable; 'qrl_nav' runs 'blocks'")

    records = [bench_model(name, backends, repeats, compile=use_compile,
                           warm_up_pennylane=not args.quick, log=log) for name in models]
    for record in records:
        if parse_model_name(record['model']).family == 'classical':
            log(f"{record['model']}: our update against CleanRL's")
            compare_with_cleanrl(record, 20 if args.quick else 60)
    extra = []
    if args.stacked > 1 and kernel.available(torch.float32):
        extra += [{**bench_stacked_update(name, args.stacked, 10 if args.quick else 40),
                   'model': f'stacked:{name}'}
                  for name in models if parse_model_name(name).family == 'quantum']
    environment = env_steps_per_s(200 if args.quick else 1000)
    if args.plot:
        qubits = (4, 8, 12) if args.quick else SCALING_QUBITS
        points = scaling(qubits, SCALING_LAYERS, 3 if args.quick else 5,
                         with_pennylane='default.qubit' in backends, log=log,
                         own_backends=tuple(b for b in backends if b in OWN_METHODS))
        plot_scaling(points, args.plot, torch.get_num_threads())
        log(f'wrote {args.plot}')
    if args.json:
        print(json.dumps({'env_steps_per_s': environment, 'models': records + extra}))
    else:
        print(markdown(records))
        for record in records:
            for backend, value in record.get('update_ms_back_to_back', {}).items():
                print(f"{record['model']} {backend}: {value:.2f} ms per update back to back")
        for record in extra:
            if record['model'].startswith('stacked:'):
                print(f"\n{record['model'][8:]}, {record['networks']} networks stacked: "
                      f"{record['update_ms_stacked_per_network']:.2f} ms per network's update "
                      f"against {record['update_ms_single']:.2f} ms alone "
                      f"({record['ratio']:.2f}x)")
        print(f"\nenvironment (3x3, per CPU second): {environment['physics']:.0f} steps/s "
              f"with physics, {environment['kinematic']:.0f} kinematic")
        print(f'\nqrl_nav: {DEFAULT_METHOD!r} (C kernel); qrl_nav_torch: '
              f"{OWN_METHODS['qrl_nav_torch']!r}, compile: {use_compile}")
        print(f'peak memory: {_peak_rss_mb():.0f} MiB; threads: {torch.get_num_threads()}')
    return 0


def run_bench_topics(args: argparse.Namespace) -> int:
    """Time nodes over topics: lockstep steps/s and the DDS round trip, on loopback."""
    from qrl_nav.bench.topics import bench_lockstep, bench_round_trip

    load_before = os.getloadavg()[0]
    records = {'round_trip': bench_round_trip(args.round_trips),
               'lockstep': [bench_lockstep(args.steps, scan_rays=rays) for rays in args.scan_rays],
               'load_average_before': round(load_before, 2)}
    if args.json:
        print(json.dumps(records))
        return 0
    trip = records['round_trip']
    print(f'DDS round trip (loopback, {trip["payload_bytes"]} B): median '
          f'{trip["median_us"]:.0f} us, p99 {trip["p99_us"]:.0f} us')
    for rays, lockstep in zip(args.scan_rays, records['lockstep']):
        print(f'lockstep sim_node + agent_node, {rays} rays: {lockstep["steps_per_s"]:.0f} '
              f'steps/s ({lockstep["steps_per_s_cpu_bound"]:.0f} if CPU-bound alone)')
    print(f'load average before: {load_before:.2f} on {os.cpu_count()} cores')
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    """
    Register ``qrl-nav bench`` and ``qrl-nav bench-topics``.

    :param subparsers: the ``qrl-nav`` subparsers
    """
    parser = subparsers.add_parser(
        'bench', help='time the circuit simulators against PennyLane',
        description=DESCRIPTION)
    parser.add_argument('--models', nargs='+', metavar='NAME',
                        help=f'models (default: {" ".join(DEFAULT_MODELS)})')
    parser.add_argument('--quick', action='store_true',
                        help=f'{" ".join(QUICK_MODELS)}, few repeats, qrl_nav_torch '
                             'uncompiled, no PennyLane warm-up: under a minute on an idle '
                             'machine')
    parser.add_argument('--json', action='store_true', help='print JSON records')
    parser.add_argument('--plot', metavar='FILE.png', help='write the scaling plot')
    parser.add_argument('--no-pennylane', action='store_true',
                        help='time this project only')
    parser.add_argument('--backends', nargs='+', choices=BACKENDS, default=list(BACKENDS),
                        help='backends to time (default: all; qrl_nav always runs)')
    parser.add_argument('--compile', dest='compile', action='store_true', default=None,
                        help='torch.compile the qrl_nav_torch circuits (default unless '
                             '--quick; the C kernel of qrl_nav is compiled already)')
    parser.add_argument('--no-compile', dest='compile', action='store_false')
    parser.add_argument('--threads', type=int, default=1, help='torch threads (default 1)')
    parser.add_argument('--stacked', type=int, default=4, metavar='N',
                        help='also time N circuit networks updated as one stack against one '
                             'alone (train --seeds; default 4, 0 to skip)')
    parser.add_argument('--repeats', type=int, default=0,
                        help='measurements of this project per operation')
    parser.set_defaults(func=_bench_command)

    topics = subparsers.add_parser(
        'bench-topics', help='lockstep steps/s over topics and the DDS round trip (loopback)')
    topics.add_argument('--steps', type=int, default=500, help='lockstep steps to time')
    topics.add_argument('--scan-rays', type=int, nargs='+', default=[360, 24])
    topics.add_argument('--round-trips', type=int, default=1000)
    topics.add_argument('--json', action='store_true')
    topics.set_defaults(func=run_bench_topics)


