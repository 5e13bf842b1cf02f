# The paper's Table 1: 13 architectures x 3 mazes x seeds 1, 2, 3, 120,000 steps each,
# every setting at TrainConfig's defaults (the paper's).
#   qrl-nav sweep config/sweeps/table1.yaml --out runs/table1
description: the paper's Table 1
models: [q_4_3, q_4_5, q_8_3, q_8_5, h_4_3, h_4_5, h_8_3, h_8_5,
         c_7_7, c_10_10, c_12_12, c_16_16, c_256_256]
mazes: [3x3, 4x4, 5x5]
seeds: [1, 2, 3]
steps: 120000
overrides: {}
