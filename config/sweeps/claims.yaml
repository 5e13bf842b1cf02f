# The claims sweep: seeds 4-20 of the four models the paper's headline claims compare, on
# every maze, with exactly Table 1's settings (no overrides), so they pool with its seeds
# 1-3. Round by round: every (model, maze) gets seeds 4-6 before any gets 7-9, and so on;
# a round's three seeds train stacked in one process (bit-identical to single runs).
#   qrl-nav sweep config/sweeps/claims.yaml --out runs/claims
description: the claims sweep (seeds 4-20 of the headline models)
models: [q_8_5, c_256_256, q_8_3, c_16_16]
mazes: [3x3, 4x4, 5x5]
seeds: [4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
steps: 120000
overrides: {}
order: seeds
stack: 3
