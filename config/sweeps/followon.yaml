# The claims sweep's follow-on: seeds 4-20 of the next models the issue named once the
# headline models were done (h_4_5, q_4_5, h_8_5), on every maze, with exactly Table 1's
# settings (no overrides), so they pool with its seeds 1-3. Round by round, as the claims
# sweep: every (model, maze) gets seeds 4-6 before any gets 7-9; a round's three seeds
# train stacked in one process (bit-identical to single runs).
#   scripts/claims_sweep.sh followon
description: the claims sweep's follow-on (seeds 4-20 of h_4_5, q_4_5, h_8_5)
models: [h_4_5, q_4_5, h_8_5]
mazes: [3x3, 4x4, 5x5]
seeds: [4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20]
steps: 120000
overrides: {}
order: seeds
stack: 3
