# The late-swing study: c_256_256 on 5x5 with Adam's learning rate 3e-4 for actor and
# critic (CleanRL's DDPG default) instead of the paper's 1e-3; everything else at
# TrainConfig's defaults.
model: c_256_256
maze: 5x5
seed: 1
checkpoint_every: 1000
ddpg:
  learning_rate: 0.0003
