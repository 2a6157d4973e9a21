# Named hyperparameter presets of the DDPG + HER learner (grasp_learner.config.DDPGHERConfig).
# Every key is a DDPGHERConfig field; keys a preset leaves out keep the dataclass defaults.

# Plappert et al. (2018), "Multi-Goal Reinforcement Learning", Table 11. Identical to the
# DDPGHERConfig defaults.
her_paper: &her_paper
  hidden_sizes: [256, 256, 256]
  max_u: 1.0
  actor_lr: 0.001
  critic_lr: 0.001
  buffer_size: 1000000
  polyak: 0.95
  action_l2: 1.0
  clip_obs: 200.0
  norm_clip: 5.0
  norm_eps: 0.01
  gamma: 0.98
  clip_return: true
  batch_size: 256
  n_rollouts_per_cycle: 2
  n_cycles: 50
  n_batches: 40
  n_test_rollouts: 10
  random_eps: 0.3
  noise_eps: 0.2
  replay_strategy: future
  replay_k: 4
  n_epochs: 50
  n_workers: 1
  torch_threads: 1
  seed: 0
  success_target: 0.95

# Reach, sized for a 2-core CPU: small networks and short epochs so that the early-stopping
# check runs often and the target success rate is reached quickly.
reach:
  <<: *her_paper
  hidden_sizes: [64, 64]
  n_cycles: 10

# Placeholders: the paper's values until these tasks are tuned.
push:
  <<: *her_paper
slide:
  <<: *her_paper
pick_and_place:
  <<: *her_paper
