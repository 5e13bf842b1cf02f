# The late-swing study: c_256_256 on 5x5 with exploration noise std 0.5 (wheel units)
# instead of the paper's 1.0; everything else at TrainConfig's defaults.
model: c_256_256
maze: 5x5
seed: 1
checkpoint_every: 1000
ddpg:
  exploration_noise: 0.5
