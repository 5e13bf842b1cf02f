# A sweep of a few hundred steps per run (seconds), for tests and to try the command:
#   qrl-nav sweep config/sweeps/tiny.yaml --out runs/tiny
description: a tiny sweep (tests)
models: [c_7_7, q_4_3]  # c_7_7 first: its runs are done when q_4_3's are killed
mazes: [3x3]
seeds: [1, 2]
steps: 400
overrides:
  checkpoint_every: 100
  eval_episodes: 2
  ddpg: {learning_starts: 100}
