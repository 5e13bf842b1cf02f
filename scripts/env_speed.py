# Copyright 2026 The qrl_nav authors
# SPDX-License-Identifier: Apache-2.0
"""
Environment steps per CPU second of whichever checkout is first on PYTHONPATH.

For a side-by-side ratio against older code on the same machine (issue 14)::

    git worktree add --detach ../baseline b617bc3
    for code in ../baseline .; do PYTHONPATH=$code python scripts/env_speed.py 1500; done
    PYTHONPATH=. python scripts/env_speed.py 1500 0.02   # this code at a 20 ms physics step

MazeEnv('3x3'), the paper's physics, seeded uniform random wheel speeds, resets included.
CPU time (``process_time``), not wall time, so a busy second core disturbs it less.
"""

import sys
import time

import numpy as np

from sim_node.env import MazeEnv


def main() -> None:
    steps = int(sys.argv[1]) if len(sys.argv) > 1 else 1500
    options = {'physics_dt_s': float(sys.argv[2])} if len(sys.argv) > 2 else {}
    env = MazeEnv(maze='3x3', **options)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    started = time.process_time()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(rng.uniform(0, 10, 2).astype(np.float32))
        if terminated or truncated:
            env.reset()
    print(f'{steps / (time.process_time() - started):.1f} steps per CPU second')


if __name__ == '__main__':
    main()
