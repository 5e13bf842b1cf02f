# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""``qrl-nav train``, ``evaluate``, ``checkpoint upgrade`` and ``policies``."""

import argparse
import json
from pathlib import Path

from qrl_nav.errors import CheckpointError, ConfigError
from qrl_nav.learner.checkpoint import load_policy, shipped_policies
from qrl_nav.learner.config import TrainConfig
from qrl_nav.learner.ddpg import ACTOR_LOSS_CLIPS
from qrl_nav.learner.evaluation import (
    evaluate_actor,
    evaluate_checkpoints,
    evaluation_config,
    final_evaluation,
)
from qrl_nav.learner.run import RESUME_KEYS, RunDir
from qrl_nav.models.circuit import ENCODING_CHOICES, LAYER0_CHOICES
from qrl_nav.models.heads import ACTOR_OUTPUTS as CIRCUIT_ACTOR_OUTPUTS
from qrl_nav.models.zoo import FEATURE_SCALINGS

# Flags that set TrainConfig fields of the same name, and DDPGConfig fields.
CONFIG_FLAGS = ('model', 'maze', 'seed', 'steps', 'checkpoint_every', 'feature_scaling',
                'circuit_actor_output', 'circuit_layer0', 'circuit_encoding', 'reward_variant',
                'compile', 'tail_average_steps')
DDPG_FLAGS = ('learning_starts', 'exploration_noise', 'actor_loss_clip')


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    train = subparsers.add_parser('train', help='train a DDPG agent in-process')
    train.add_argument('--config', help='experiment YAML (TrainConfig keys); flags override')
    train.add_argument('--model', help='zoo name, e.g. q_8_5, h_4_5, c_256_256')
    train.add_argument('--maze', help='3x3, 4x4, 5x5 or a maze YAML')
    train.add_argument('--seed', type=int)
    train.add_argument('--seeds', type=int, nargs='+', metavar='SEED',
                       help='train these seeds in one process, networks stacked; runs go to '
                            '<out>_s<seed> (default out: runs/<model>_<maze>)')
    train.add_argument('--steps', type=int, help='total environment steps (default 120000)')
    train.add_argument('--checkpoint-every', type=int)
    train.add_argument('--feature-scaling', choices=FEATURE_SCALINGS)
    train.add_argument('--circuit-actor-output', choices=CIRCUIT_ACTOR_OUTPUTS,
                       help="circuit actor: 'linear' w<Z> (paper) or 'tanh' tanh(w<Z>)")
    train.add_argument('--circuit-layer0', choices=LAYER0_CHOICES,
                       help="circuit layer 0: 'entangled' RX RY RZ + CZ ring (paper, default) "
                            "or 'rotations' RX RY RZ only")
    train.add_argument('--circuit-encoding', choices=ENCODING_CHOICES,
                       help="encoding axis of position k: 'xyz' X, Y, Z, X, ... (default), "
                            "'x', 'y' or 'z' one axis")
    train.add_argument('--tail-average-steps', type=int, metavar='W',
                       help="average the actor's weights over the last W steps (one snapshot "
                            'per 1,000) into policy_tail.pt, tested beside the final actor '
                            '(default 20000; 0: none); training is unchanged')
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
    source.add_argument('--run', help='run directory (uses its policy.pt and config.yaml)')
    source.add_argument('--policy', help='shipped policy name or policy file')
    evaluate.add_argument('--maze', help='default: the maze the policy was trained on')
    evaluate.add_argument('--episodes', type=int, default=10)
    evaluate.add_argument('--seed', type=int,
                          help="seed of the start noise (default: the run's, 1000)")
    evaluate.add_argument('--json', action='store_true')
    evaluate.add_argument('--plot', metavar='FILE.png', help='draw the test trajectories')
    evaluate.add_argument('--checkpoints', action='store_true',
                          help="with --run: every checkpoint's actor (policies/), written to "
                               'checkpoint_evals.csv in the run')
    evaluate.add_argument('--shots', type=int, metavar='N',
                          help='circuit actors: estimate each <Z> from N shots of the measured '
                               'qubits, seeded by --seed (default: exact values)')
    evaluate.add_argument('--noise', metavar='CHANNELS',
                          help='circuit actors: exact density-matrix noise, e.g. '
                               "'depolarizing:0.001,readout:0.02' (channels: depolarizing:P "
                               'or P2/P1, amplitude_damping:G, phase_damping:G, readout:P)')
    evaluate.add_argument('--backend', metavar='NAME',
                          help='circuit actors: run on Qiskit Aer with the noise model, gates '
                               "and coupling map of a qiskit-ibm-runtime fake backend (e.g. "
                               "'fake_torino'; needs the hardware extra)")
    evaluate.set_defaults(func=run_evaluate)

    checkpoint = subparsers.add_parser('checkpoint', help='checkpoint files')
    checkpoint_commands = checkpoint.add_subparsers(dest='checkpoint_command', required=True,
                                                    metavar='COMMAND')
    upgrade = checkpoint_commands.add_parser(
        'upgrade', help='convert a trusted checkpoint of format version 1 to version 2',
        description='Version 1 checkpoints pickled numpy arrays, which qrl_nav no longer '
                    'unpickles (a crafted file could run code). This loads one you trust '
                    'with weights_only=False, once, and rewrites it in the safe format.')
    upgrade.add_argument('path', help='checkpoint.pt or its run directory')
    upgrade.set_defaults(func=run_checkpoint_upgrade)

    policies = subparsers.add_parser('policies', help='list the shipped pretrained policies')
    policies.add_argument('--json', action='store_true')
    policies.set_defaults(func=run_policies)


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """Build a TrainConfig from ``--config`` and the flags that override it."""
    values = TrainConfig.from_yaml(args.config).to_dict() if args.config else {}
    values.update({key: getattr(args, key) for key in CONFIG_FLAGS
                   if getattr(args, key) is not None})
    values['ddpg'] = {**values.get('ddpg', {}),
                      **{key: getattr(args, key) for key in DDPG_FLAGS
                         if getattr(args, key) is not None}}
    config = TrainConfig.from_dict(values)
    from qrl_nav.models.zoo import parse_model_name
    from sim_node.mazes import load_maze
    parse_model_name(config.model)  # fail before any work on a bad name
    load_maze(config.maze)
    return config


def _print_evaluation(out: Path, config: TrainConfig) -> None:
    print(json.dumps({'run': str(out), **final_evaluation(out, config)}))


def _refuse_existing(out: Path, hint: str) -> None:
    if RunDir(out).checkpoint_path.exists():
        raise CheckpointError(f'{out} already holds a run; {hint}')


def run_train(args: argparse.Namespace) -> int:
    if args.from_bag:
        return run_train_from_bags(args)
    if args.seeds:
        return run_train_stacked(args)
    from qrl_nav.learner.trainer import Trainer

    if args.resume:
        out = Path(args.resume)
        expect = {key: getattr(args, key.removeprefix('ddpg.'), None) for key in RESUME_KEYS}
        # A run trained to the end but stopped before its evaluation (a sweep killed there)
        # is only evaluated; one already evaluated stays an error.
        unevaluated = not args.no_eval and not (out / 'eval.json').exists()
        trainer = Trainer.resume(out, steps=args.steps, expect=expect,
                                 finished_ok=unevaluated and args.steps is None)
        if trainer.global_step >= trainer.config.steps:
            print(f'{out} is trained ({trainer.global_step} steps); evaluating')
            if not (out / 'summary.json').exists():  # stopped inside finish()
                trainer.write_results()
            _print_evaluation(out, trainer.config)
            return 0
        print(f'resuming {out} at step {trainer.global_step}')
    else:
        config = config_from_args(args)
        out = Path(args.out or f'runs/{config.model}_{config.maze}_s{config.seed}')
        _refuse_existing(out, f'use --resume {out} or another --out')
        trainer = Trainer(config, out)
    trainer.run(progress=not args.quiet)
    print(f'trained {trainer.global_step} steps in {trainer.wall_s:.0f} s -> {out}')
    if not args.no_eval:
        _print_evaluation(out, trainer.config)
    return 0


def run_train_stacked(args: argparse.Namespace) -> int:
    from qrl_nav.learner.stacked import StackedTrainer, seed_dirs

    for flag in ('seed', 'resume'):
        if getattr(args, flag) is not None:
            raise ConfigError(f'--seeds and --{flag} exclude each other (resume a stacked '
                              f'run seed by seed: --resume <out>_s<seed>)')
    config = config_from_args(args)
    dirs = seed_dirs(args.out or f'runs/{config.model}_{config.maze}', args.seeds)
    for out in dirs:
        _refuse_existing(out, 'use another --out')
    stacked = StackedTrainer(config, args.seeds, dirs)
    stacked.run(progress=not args.quiet)
    wall_s = stacked.trainers[0].wall_s
    print(f'trained seeds {args.seeds} for {config.steps} steps each in {wall_s:.0f} s -> '
          f'{", ".join(str(d) for d in dirs)}')
    if not args.no_eval:
        for trainer in stacked.trainers:
            _print_evaluation(trainer.out_dir, trainer.config)
    return 0


def run_train_from_bags(args: argparse.Namespace) -> int:
    from qrl_nav.learner.offline import train_from_bags

    if args.steps is None:
        args.steps = 10_000
    config = config_from_args(args)
    out = Path(args.out or f'runs/{config.model}_from_bags_s{config.seed}')
    summary = train_from_bags(config, args.from_bag, out, progress=not args.quiet,
                              maze=args.maze)
    print(f'{summary["updates"]} updates on {summary["transitions"]} transitions from '
          f'{len(args.from_bag)} bag(s) in {summary["wall_s"]:.0f} s -> {out}')
    if not args.no_eval:
        _print_evaluation(out, config)
    return 0


def run_evaluate(args: argparse.Namespace) -> int:
    if args.checkpoints:
        if args.shots is not None or args.noise or args.backend:
            raise ConfigError('--checkpoints evaluates exactly; --shots, --noise and '
                              '--backend take one actor (--run or --policy)')
        if not args.run:
            raise ConfigError('--checkpoints needs --run DIR')
        for row in evaluate_checkpoints(args.run, args.episodes, args.seed, args.maze):
            print(json.dumps(row) if args.json else
                  f'step {row["global_step"]:>7}: {row["successes"]}/{row["episodes"]} '
                  f'successes, reward {row["reward_mean"]:.2f}')
        return 0
    readout = {key: getattr(args, key) for key in ('shots', 'noise', 'backend')
               if getattr(args, key) is not None}
    actor, metadata = load_policy(args.run or args.policy)
    config = evaluation_config(actor, metadata, args.maze, args.seed, run_dir=args.run)
    maze = config.maze
    if readout:
        from qrl_nav.learner.hardware import hardware_actor
        actor = hardware_actor(actor, seed=config.eval_seed, **readout)
    result = evaluate_actor(actor, config, args.episodes, record_paths=bool(args.plot))
    result.update(readout)
    if getattr(getattr(actor, 'circuit', None), 'stats', None):  # transpiled for a backend
        result['transpiled'] = actor.circuit.stats
    paths = result.pop('paths', None)
    if args.plot:
        from qrl_nav.render import plot_trajectory
        from sim_node.mazes import load_maze
        title = (f'{actor.model_name} on {maze}: {result["successes"]}/{args.episodes}, '
                 f'reward {result["reward_mean"]:.2f}')
        plot_trajectory(load_maze(maze), paths, args.plot, title=title)
    if args.json:
        print(json.dumps({'policy': args.run or args.policy, 'maze': maze, **result}))
    else:
        steps = 'nan' if result['steps_mean'] is None else \
            f'{result["steps_mean"]:.2f} +- {result["steps_std"]:.2f}'
        mode = ''.join(f', {key} {value}' for key, value in readout.items())
        if 'transpiled' in result:
            stats = result['transpiled']
            print(f'transpiled for {stats["backend"]} on qubits {stats["physical_qubits"]}: '
                  f'depth {stats["depth"]}, {stats["two_qubit_gates"]} two-qubit gates '
                  f'(logical: depth {stats["logical_depth"]}, '
                  f'{stats["logical_two_qubit_gates"]} CZ)')
        print(f'{actor.model_name} on {maze}{mode}: {result["successes"]}/{result["episodes"]} '
              f'successes, reward {result["reward_mean"]:.2f} +- {result["reward_std"]:.2f}, '
              f'steps {steps}')
    return 0


def run_checkpoint_upgrade(args: argparse.Namespace) -> int:
    from qrl_nav.learner.checkpoint import upgrade_file

    print(upgrade_file(args.path))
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
