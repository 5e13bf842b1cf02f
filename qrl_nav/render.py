# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Every plot of the project: mazes from above, driven paths, training curves (matplotlib).

Both sides use it: the simulator (``MazeEnv.render``, ``qrl-nav calibrate --plot``) and
the learner and nodes (evaluation trajectories, training curves, bag and deploy plots).
matplotlib is imported inside the functions, so importing this module costs nothing.
"""

import math
from pathlib import Path

import numpy as np

from qrl_nav.mdp.kinematics import DiffDrive
from qrl_nav.mdp.reward import THRESHOLDS
from sim_node.mazes import WALL_THICKNESS_M, Maze, load_maze

_DEFAULT_DRIVE = DiffDrive()


def save_figure(fig, out_png, dpi: float | str = 120) -> Path:
    """Lay out ``fig`` and write it to ``out_png`` (folders made); return the path."""
    fig.tight_layout()
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_png, dpi=dpi)
    return out_png


def draw_maze(ax, maze: Maze | str) -> None:
    """
    Draw a maze from above on a matplotlib axes: walls, boxes, cylinders, start, goal.

    :param ax: matplotlib axes
    :param maze: maze or name
    """
    from matplotlib import patches

    maze = load_maze(maze)
    size_m, wall_m = maze.size, WALL_THICKNESS_M
    for xy, width, height in (((-wall_m, -wall_m), size_m + 2 * wall_m, wall_m),
                              ((-wall_m, size_m), size_m + 2 * wall_m, wall_m),
                              ((-wall_m, 0.0), wall_m, size_m),
                              ((size_m, 0.0), wall_m, size_m)):
        ax.add_patch(patches.Rectangle(xy, width, height, color='0.4'))
    for box in maze.boxes:
        (cx, cy), (hx, hy) = box.center_xy, box.half_extents_xy
        ax.add_patch(patches.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy,
                                       color='tab:blue', alpha=0.8))
    for cylinder in maze.cylinders:
        ax.add_patch(patches.Circle(cylinder.center_xy, cylinder.radius_m, color='tab:red',
                                    alpha=0.8))
    ax.add_patch(patches.Circle(maze.goal_xy, maze.goal_radius_m, color='tab:green',
                                alpha=0.35, label='goal'))
    ax.plot(*maze.start_xy, marker='o', color='k', markersize=4)
    ax.set_xlim(-wall_m - 0.05, size_m + wall_m + 0.05)
    ax.set_ylim(-wall_m - 0.05, size_m + wall_m + 0.05)
    ax.set_aspect('equal')
    ax.set_xticks(range(int(math.ceil(size_m)) + 1))
    ax.set_yticks(range(int(math.ceil(size_m)) + 1))
    ax.grid(True, color='0.85', linewidth=0.5)
    ax.set_xlabel('x (m)')
    ax.set_ylabel('y (m)')


def plot_trajectory(maze: Maze | str, xy_path, out_png, title: str | None = None,
                    base_radius_m: float = _DEFAULT_DRIVE.base_radius_m) -> Path:
    """
    Write a top view of the maze with a driven path as PNG.

    :param maze: maze or name
    :param xy_path: the robot's positions [(x, y), ...], or several such paths (episodes)
    :param out_png: output file (parent directories are created)
    :param title: plot title; default the maze name and step count
    :param base_radius_m: footprint radius drawn at the last pose
    :return: the written path
    """
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import patches
    import matplotlib.pyplot as plt

    maze = load_maze(maze)
    nested = len(xy_path) > 0 and np.ndim(xy_path[0]) == 2
    paths = [np.asarray(path, dtype=float).reshape(-1, 2)
             for path in (xy_path if nested else [xy_path])]
    fig, ax = plt.subplots(figsize=(4.5, 4.5), dpi=120)
    try:
        draw_maze(ax, maze)
        for index, xy in enumerate(p for p in paths if len(p)):
            ax.plot(xy[:, 0], xy[:, 1], '-o', color='tab:orange', markersize=2.5,
                    linewidth=1.2, alpha=1.0 if len(paths) == 1 else 0.5,
                    label='robot' if index == 0 else None)
            ax.add_patch(patches.Circle(xy[-1], base_radius_m, fill=False,
                                        color='tab:orange', linewidth=1.0))
        steps = max(len(paths[0]) - 1, 0) if paths else 0
        ax.set_title(title or f'maze {maze.name}: {steps} steps')
        return save_figure(fig, out_png, dpi='figure')
    finally:
        plt.close(fig)


def render_rgb(maze: Maze, xy_path, pose) -> np.ndarray:
    """Return a top view as an RGB uint8 array (H, W, 3), for ``MazeEnv.render``."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import patches
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4, 4), dpi=80)
    try:
        draw_maze(ax, maze)
        xy = np.asarray(xy_path, dtype=float).reshape(-1, 2)
        if len(xy):
            ax.plot(xy[:, 0], xy[:, 1], '-', color='tab:orange', linewidth=1.2)
        x, y, yaw = pose
        radius_m = DiffDrive().base_radius_m
        ax.add_patch(patches.Circle((x, y), radius_m, fill=False, color='k'))
        ax.plot([x, x + radius_m * math.cos(yaw)], [y, y + radius_m * math.sin(yaw)], 'k-')
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    finally:
        plt.close(fig)


def plot_curves(curves: list[tuple[str, str, np.ndarray, np.ndarray]], out_png,
                window: int = 20) -> Path:
    """
    Write training curves (episode return against environment step) with t1 and t2 lines.

    :param curves: (label, maze, global steps, returns) per run
    :param out_png: output file
    :param window: moving-average window (episodes)
    :return: the written path
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5))
    try:
        mazes = sorted({maze for _, maze, _, _ in curves})
        for label, _, steps, returns in curves:
            size = max(1, min(window, len(returns)))
            smoothed = np.convolve(returns, np.ones(size) / size, mode='valid')
            ax.plot(steps[size - 1:], smoothed, label=label)
        for maze in mazes:
            if maze in THRESHOLDS:
                t1, t2 = THRESHOLDS[maze]
                ax.axhline(t1, color='green', linestyle='--', linewidth=1,
                           label=f't1 {maze} ({t1})')
                ax.axhline(t2, color='red', linestyle='--', linewidth=1,
                           label=f't2 {maze} ({t2})')
        ax.set_xlabel('environment step')
        ax.set_ylabel(f'episode return (mean of {window})')
        ax.set_title('training curves, maze ' + ', '.join(mazes))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc='lower right')
        return save_figure(fig, out_png)
    finally:
        plt.close(fig)


def plot_scaling(points: list[dict], path: str, threads: int) -> None:
    """
    Write the scaling plot (time against qubits, one line per backend and depth) as PNG.

    :param points: records from :func:`scaling`
    :param path: output file
    :param threads: torch threads of the measurement, for the title
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.4, 4.2))
    series = sorted({(point['backend'], point['layers']) for point in points})
    for backend, n_layers in series:
        chosen = [p for p in points if p['backend'] == backend and p['layers'] == n_layers]
        axes.plot([p['qubits'] for p in chosen], [p['critic_fb_ms'] for p in chosen],
                  marker='o', label=f'{backend}, {n_layers} layers')
    axes.set_yscale('log')
    axes.set_xlabel('qubits')
    axes.set_ylabel('critic forward+backward, batch 64 (ms)')
    axes.set_title(f'Circuit simulation cost, {threads} thread(s), uncompiled')
    axes.grid(True, which='both', alpha=0.3)
    axes.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def plot_hardware_results(rows: list[dict], out_png) -> Path:
    """
    Write the hardware study's plot: success rate against shots and against noise.

    :param rows: ``scripts/hardware_results.py``'s rows (policy, maze, mode, successes,
        episodes; modes 'exact', 'shots:N', 'depolarizing:P', 'backend:NAME')
    :param out_png: output file
    :return: the written path
    """
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, (shots_ax, noise_ax) = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    try:
        def rate(row: dict) -> float:
            return int(row['successes']) / int(row['episodes'])

        def points(own: list[dict], kind: str) -> tuple[list[float], list[float]]:
            chosen = sorted((float(row['mode'].split(':')[1]), rate(row)) for row in own
                            if row['mode'].startswith(kind + ':'))
            return [x for x, _ in chosen], [y for _, y in chosen]

        for policy in sorted({row['policy'] for row in rows}):
            own = [row for row in rows if row['policy'] == policy]
            exact = [rate(row) for row in own if row['mode'] == 'exact']
            line, = shots_ax.plot(*points(own, 'shots'), marker='o', label=policy)
            noise_ax.plot(*points(own, 'depolarizing'), marker='o', color=line.get_color(),
                          label=policy)
            for ax in (shots_ax, noise_ax):
                for value in exact:
                    ax.axhline(value, color=line.get_color(), linestyle=':', linewidth=1)
            for row in own:
                if row['mode'].startswith('backend:'):
                    noise_ax.scatter([2e-2], [rate(row)], marker='*', s=120,
                                     color=line.get_color(),
                                     label=f'{policy} on {row["mode"].split(":")[1]}')
        shots_ax.set_xscale('log', base=2)
        shots_ax.set_xlabel('shots per expectation value (dotted: exact)')
        shots_ax.set_ylabel('success rate')
        noise_ax.set_xscale('log')
        noise_ax.set_xlabel('two-qubit depolarizing rate P (one-qubit P/10); star: device')
        for ax in (shots_ax, noise_ax):
            ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
        noise_ax.legend(fontsize=8, loc='lower left')
        return save_figure(fig, out_png)
    finally:
        plt.close(fig)
