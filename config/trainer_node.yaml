# SPDX-License-Identifier: Apache-2.0
# trainer_node: DDPG over topics (see qrl_nav/nodes/trainer_node.py); defaults are
# TrainConfig's and DDPGConfig's (qrl_nav/learner/config.py, qrl_nav/learner/ddpg.py),
# the paper's settings.
#   ros2 run qrl_nav trainer_node --ros-args --params-file config/trainer_node.yaml
/**/trainer_node:
  ros__parameters:
    model: 'q_8_5'             # zoo name: q_<qubits>_<layers>, h_<q>_<l>, c_<h1>_<h2>
    maze: '3x3'
    seed: 1
    steps: 120000              # total environment steps
    checkpoint_every: 10000    # steps between checkpoints (at episode ends)
    feature_scaling: 'raw'     # 'raw' or 'pi'
    circuit_actor_output: 'linear'  # 'linear' w<Z> (paper) or 'tanh' tanh(w<Z>)
    circuit_layer0: 'entangled'  # 'entangled' RX RY RZ + CZ ring (paper) or 'rotations'
    circuit_encoding: 'xyz'    # encoding axes by position: 'xyz', 'x', 'y' or 'z'
    reward_variant: 'progress'
    max_episode_steps: 100
    threads: 1
    output_dir: 'runs/trainer_node'  # checkpoint.pt, policy.pt, episodes.csv, bag_<n>/
    max_range_m: 5.0           # these must match sim_node's
    wheel_radius_m: 0.035
    wheel_separation_m: 0.23
    wheel_speed_min_radps: 0.0
    wheel_speed_max_radps: 10.0
    publish_weights_every: 10  # DDPG updates between policy_weights messages
    answer_timeout_s: 3.0      # re-send the reset after this long without an observation
    record_bag: true
    learn: true                # false: only run episodes with agent_node's policy (evaluation)
    episodes: 0                # stop after this many episodes (0: after steps)
    ddpg:
      gamma: 0.99
      tau: 0.005
      batch_size: 64
      buffer_size: 20000
      learning_starts: 5000
      learning_rate: 0.001
      output_learning_rate: 0.01
      exploration_noise: 1.0   # unused here: agent_node adds the noise (its parameter)
      noise_units: 'wheel'
      policy_frequency: 2
      clip_actions: true       # clip actor actions to the bounds in the TD target
      actor_loss_clip: 'clip'  # actor loss: clip, straight_through, invert or none (qrl_nav/learner/ddpg.py)
