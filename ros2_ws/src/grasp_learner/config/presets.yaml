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

# The three object tasks, tuned for a small CPU (2 cores): the paper's values, with each cycle's
# gradient updates overlapped with its rollouts (overlap_updates). Updates are ~60 % of a
# sequential epoch and run on one core while the sim nodes wait; overlapped, the second core
# runs the sim nodes meanwhile: 1.34x the env steps/s on Push (164 -> 221, 2 sim nodes). More
# updates per cycle then make the update thread the bottleneck again (n_batches 50: 201 env
# steps/s, 60: 180, 80: 142), so n_batches stays at 40.
object_tasks: &object_tasks
  <<: *her_paper
  overlap_updates: true

push:
  <<: *object_tasks
slide:
  <<: *object_tasks
pick_and_place:
  <<: *object_tasks

# PickAndPlace learning from demonstrations as in Nair et al. (2018), "Overcoming Exploration in
# Reinforcement Learning with Demonstrations": the pick_and_place preset, and every update also
# draws 128 transitions from the demonstration bags (`train --demos BAG ...`) with a
# behaviour-cloning term in the actor loss, Q-filtered. Why: with sparse rewards the object is
# rarely lifted by exploration alone, so without demonstrations HER has little in the air to
# relabel (the pick_and_place preset reaches 0.4 test success after 910k env steps on 2 cores).
# bc_weight 1000 is their lambda_2 * N_D / lambda_1 = 0.0078 * 128 / 1e-3 (see DDPGHERConfig).
# Without --demos it trains exactly as pick_and_place. Measured (2 cores, 2 sim nodes, 100
# scripted demonstrations, seed 0, one run): 0.84 on 100 held-out episodes after 150k env steps
# (29.6 min at 84 env steps/s), 0.89 after 200k (39.8 min), against 0.4 test success after 910k
# without demonstrations.
pick_and_place_demos:
  <<: *object_tasks
  demo_batch_size: 128
  bc_weight: 1000.0
  q_filter: true
