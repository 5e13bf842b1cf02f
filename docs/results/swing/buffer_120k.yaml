# The late-swing study: c_256_256 on 5x5, the replay buffer holding every transition of
# the run (120,000) instead of the paper's 20,000; everything else at TrainConfig's defaults.
model: c_256_256
maze: 5x5
seed: 1
checkpoint_every: 1000
ddpg:
  buffer_size: 120000
