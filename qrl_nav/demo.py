# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""`qrl-nav demo`: the README's main job, end to end on the default 3x3 maze.

1. Evaluate a shipped policy in-process and draw its test trajectories.
2. Run `sim_node` and `agent_node` as separate processes over DDS (loopback), a few
   episodes in lockstep, recorded to a rosbag2 MCAP bag; print success / reward / steps
   and draw the trajectory read back from the bag.
3. Train a classical agent for a short budget and draw its learning curve.
"""

import argparse
import json
from pathlib import Path
import time

from qrl_nav.learner.checkpoint import load_policy

DEMO_POLICY = 'q_8_5_3x3'  # the paper's 8-qubit, 5-layer circuit, 851 weights


def step_evaluate(out: Path, policy: str, maze: str) -> dict:
    from qrl_nav.learner.evaluation import evaluate_actor, evaluation_config
    from qrl_nav.render import plot_trajectory
    from sim_node.mazes import load_maze

    actor, metadata = load_policy(policy)
    config = evaluation_config(actor, metadata, maze)
    result = evaluate_actor(actor, config, episodes=10, record_paths=True)
    paths = result.pop('paths')
    plot_trajectory(load_maze(maze), paths, out / 'eval_trajectories.png',
                    title=f'{policy}: {result["successes"]}/10, reward '
                          f'{result["reward_mean"]:.2f}')
    return result


def step_dds(out: Path, policy: str, maze: str, episodes: int) -> dict:
    from qrl_nav.nodes.deploy import run_dds_episodes

    return run_dds_episodes(policy, maze, episodes, out / 'dds')


def run_command(*argv: str) -> int:
    """Run ``qrl-nav train`` or ``plot`` as a user does (not via qrl_nav.cli, which imports us)."""
    from qrl_nav.learner import cli as learner_cli
    from qrl_nav.results import figures

    parser = argparse.ArgumentParser(prog='qrl-nav')
    subparsers = parser.add_subparsers(dest='command', required=True)
    for module in (learner_cli, figures):
        module.add_commands(subparsers)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def step_train(out: Path, maze: str, steps: int) -> dict:
    run = out / 'train_c_64_64'
    if run.exists():
        import shutil
        shutil.rmtree(run)
    run_command('train', '--model', 'c_64_64', '--maze', maze, '--seed', '1',
                '--steps', str(steps), '--learning-starts', '2000', '--out', str(run))
    run_command('plot', str(run), '--out', str(out / 'training_curve.png'))
    return json.loads((run / 'eval.json').read_text())


def run_demo(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    summary = {}
    print(f'[1/3] evaluating the shipped policy {args.policy} on {args.maze} (in-process)')
    summary['evaluate'] = step_evaluate(out, args.policy, args.maze)
    print(json.dumps(summary['evaluate']))
    print(f'      -> {out / "eval_trajectories.png"}')
    print(f'[2/3] sim_node + agent_node over DDS (loopback), {args.episodes} episodes')
    summary['dds'] = step_dds(out, args.policy, args.maze, args.episodes)
    print(json.dumps({k: v for k, v in summary['dds'].items() if k != 'episodes_detail'}))
    print(f'[3/3] training c_64_64 on {args.maze} for {args.train_steps} steps')
    summary['train'] = step_train(out, args.maze, args.train_steps)
    summary['wall_s'] = round(time.perf_counter() - started, 1)
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')
    print(f'demo done in {summary["wall_s"]:.0f} s; results in {out}/')
    return 0


def add_commands(subparsers: argparse._SubParsersAction) -> None:
    demo = subparsers.add_parser('demo', help="the README's main job (evaluate, DDS, train)")
    demo.add_argument('--out', default='runs/demo')
    demo.add_argument('--policy', default=DEMO_POLICY)
    demo.add_argument('--maze', default='3x3')
    demo.add_argument('--episodes', type=int, default=3, help='episodes over DDS')
    demo.add_argument('--train-steps', type=int, default=20_000)
    demo.set_defaults(func=run_demo)
