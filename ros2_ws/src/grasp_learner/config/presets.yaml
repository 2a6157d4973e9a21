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
#
# Cheaper updates (`./grasp bench learner --task pick_and_place --preset pick_and_place_demos
# --demos`: variants timed against the shipped update in the same run, batch 256 + 128 demo,
# 1 thread, 35 ms per update on a machine with a 2-core reference of 239 panda-gym
# PickAndPlace steps/s). Kept, in the code: the actor step no longer computes the critic's weight
# gradients (1.14x, bit-identical) and fused Adam (its step is 3x the foreach one's). Measured and
# not taken: torch.compile (0.67x after 56 s of compiling), bf16 autocast (0.34x). Faster but
# changing what is learnt, so left at the paper's values until a learning run says otherwise:
# actor_update_interval 2 (1.68x updates/s), batch 128 (1.48x updates/s, 0.99x samples/s), and
# 2 torch threads (1.31x alone, but the second core is the sim nodes' under overlap_updates).
#
# The stop rule pools 5 epochs' test episodes (50): one epoch's 10 are too few to stop on, as
# Push's consecutive epochs showed 0.3-0.8 on one run (a policy that succeeds 80 % of the time
# shows 9 or 10 of 10 in 38 % of epochs, 45 of 50 in 5 %). Reach keeps one epoch: its runs go
# from 0 to 1.0 within a few epochs.
object_tasks: &object_tasks
  <<: *her_paper
  overlap_updates: true
  success_window: 5

# Push: half the training episodes start with the closed gripper at rest beside the cube
# (contact_start_fraction), test episodes never; 80 updates per cycle; half of every batch
# draws its episodes in proportion to how far their cube moved (movement_priority); layer
# normalisation of every hidden layer; and test episodes act with the averaged weights (the
# target actor, averaged_policy). Why: from
# the neutral pose, 20 cm above the table, exploration seldom touches the cube, and HER can only
# relabel goals the cube reached; episodes that start beside it move it from the first epoch,
# and the batches then lean towards the episodes that moved it. Measured at 150k env steps
# (`./grasp bench push`, 2 sim nodes, 100 held-out episodes), seeds 0, 1, 2:
#   contact starts alone (`contact_starts`): 0.70, 0.60, 0.61 (median 0.61) against 0.30, 0.24
#     without (`today`, seeds 0, 1);
#   with 80 updates per cycle (`contact_updates_x2`): 0.78, 0.68, 0.83 (median 0.78), at
#     1.15-1.75x the wall-clock;
#   with movement_priority 0.5 as well (`contact_x2_movement`): 0.83, 0.79, 0.86 (median
#     0.83), better on every seed at the same wall-clock as 80 updates alone. The 80 updates
#     cost wall-clock: on two cores 40 per cycle step ~1.6x faster and get further in the same
#     minutes (`bench sb3`, 1500 s: 0.74 at 130k env steps with movement_priority, 0.90 first at
#     200k with 40 updates; SB3 0.14 at best in both);
#   with layer_norm as well (`contact_x2_layer_norm`): 0.88, 0.79, 0.90 (median 0.88) with the
#     latest weights, and with the averaged ones 0.90, 0.83, 0.96 (median 0.90: the goal), at
#     the same wall-clock (`bench sb3`, 1500 s: 0.80 at 110k env steps; SB3 0.12 at best). The
#     weights were chosen on 300 validation episodes (seed 777), not on the held-out ones:
#     averaged 0.93, 0.84, 0.95 against latest 0.91, 0.82, 0.91, so this preset tests with the
#     averaged weights (`contact_x2_ln_averaged`). averaged_policy changes only the test
#     episodes' actions, not the updates or the training episodes, so the runs were scored both
#     ways rather than trained again (they ran without the stop rule, which reads the test
#     episodes).
# Each "with it" below is `contact_x2_movement`, this preset without layer_norm and the averaged
# weights. Not taken (seed 0, against 0.83 for it, or 0.78 for 80 updates alone): movement_priority
# 0.8, 0.81; random_eps 0.4 and noise_eps 0.3 with it, 0.79; action_l2 0.1 with it, 0.75; 80
# updates with half the contact starts aimed away from the goal (the sim nodes'
# contact_start_aim 0.5), 0.76; with random_eps 0.2 and noise_eps 0.1, 0.68; with 40 updates,
# contact_start_fraction 0.8, 0.69; polyak 0.8, 0.56. Not taken (3 seeds): 160 critic updates
# per cycle, actor_update_interval 2 (`contact_critic_x4`), 0.76, 0.88, 0.78, the median of 80
# updates at 1.0-1.5x its wall-clock. Not taken (seeds 0, 1, against 0.83, 0.79): batch 512 with
# it (`contact_x2_move_b512`), 0.83, 0.75 at ~1.5x its wall-clock; polyak 0.98 with it
# (`contact_x2_slow_targets`, seed 0) stopped at 90k env steps, train success 0.10 against
# 0.20-0.31; cycles of one rollout and 40 updates (`contact_x2_half_cycles`, seed 0), 0.79;
# gamma 0.95 with it (`contact_x2_gamma_0.95`, seed 0), 0.71; 3-step returns (n_step 3,
# `contact_x2_n_step_3`, seed 0), 0.44: the exploring policy's later actions bias the return.
# Not taken (3 seeds): twin critics with it (`contact_x2_twin_critics`), 0.87, 0.81, 0.75 (median
# 0.81) at 1.3x its wall-clock. Not taken (the same runs, scored again): averaged_policy
# without layer_norm, 0.78, 0.82, 0.87 (median 0.82); with twin critics 0.92, 0.82, 0.81: within
# the noise of 100 episodes. Not taken (3 seeds): twin critics with 160 critic
# updates and actor_update_interval 2 (`contact_twin_critic_x4`), 0.86, 0.85, 0.84 (median 0.85;
# averaged weights 0.84, 0.93, 0.85) at ~2x its wall-clock: +0.02, within the noise.
# Measured without contact starts and not taken (2 seeds): later code's settings together
# (layer_norm, action_l2 0.01, random_eps 0.2, noise_eps 0.1): median 0.29 against 0.27; batch
# 2048: 0.40 against 0.27 at twice the wall-clock, its seeds 0.58 and 0.22.
# On the arm within the Panda's limits Push episodes last 100 steps (grasp_sim.tasks.Push says
# why): half the cycles of twice the length keep an epoch at 10k env steps, and 160 updates per
# cycle keep the 0.4 updates per env step the 80 gave with 50-step episodes.
# On that arm the goal is lost (docs/experiments/push.md): a touch no longer kicks the cube away (the
# unlimited arm's 100-460 m/s^2 did), and under the exploration noise contact starts move the cube
# more than 5 cm in 9 of 100 episodes of 100 steps, against 54 in 50 steps on the unlimited arm
# (benchmarks/push_exploration.py), so HER has few moved cubes to relabel. Seed 0, 100 held-out
# episodes: 0.15 at 150k env steps; from 100 scripted demonstrations (`./grasp demonstrate --task
# push`, then `train ... demos:=[BAG]`: every update also draws 128 demonstration transitions
# with the Q-filtered behaviour cloning of pick_and_place_demos, the learner's defaults) 0.39 at
# 140k env steps and the demonstrations' 10k, 0.49 with action_l2 0.1 as well.
# docs/results/push_limits.
push:
  <<: *object_tasks
  contact_start_fraction: 0.5
  n_cycles: 25
  n_batches: 160
  movement_priority: 0.5
  layer_norm: true
  averaged_policy: true
slide:
  <<: *object_tasks
# PickAndPlace from scratch: half the training episodes start with the cube already held
# between the fingers (grasp_start_fraction, as Andrychowicz et al. 2017 did), test episodes
# never. Why: with sparse rewards exploration alone rarely lifts the cube, so HER has few
# episodes with the object in the air to relabel; episodes that start held supply them from the
# first epoch, and the policy then learns to grasp towards them. Measured (2 sim nodes, 100
# held-out episodes): seeds 0, 1 1.00, 0.99 after 70 epochs = 700k env steps (55, 72 min), 0.81,
# 0.98 after 50; without grasp starts 0.4 test success after 910k.
# docs/results/pick_and_place_grasp_start.
# On the arm within the Panda's limits, seed 0: 0.74 held-out after 1M env steps (46 min), per-epoch
# tests 0.0-0.3 up to 450k: the goal of 0.90 is lost (docs/results/pick_and_place_limits).
# Not taken (seed 0): with layer_norm and averaged_policy as well, 0.53 held-out (averaged
# weights; 0.38 latest) after 1M env steps.
pick_and_place:
  <<: *object_tasks
  grasp_start_fraction: 0.5
# PickAndPlace learning from demonstrations as in Nair et al. (2018), "Overcoming Exploration in
# Reinforcement Learning with Demonstrations": the object tasks' learner without grasp starts,
# and every update also draws 128 transitions from the demonstration bags (`train --demos BAG
# ...`) with a behaviour-cloning term in the actor loss, Q-filtered. Why: with sparse rewards the
# object is rarely lifted by exploration alone, so without demonstrations (or grasp starts) HER
# has little in the air to relabel (0.4 test success after 910k env steps on 2 cores).
# bc_weight 1000 is their lambda_2 * N_D / lambda_1 = 0.0078 * 128 / 1e-3 (see DDPGHERConfig).
# Without --demos it trains as pick_and_place without grasp starts. Measured (2 cores, 2 sim
# nodes, 100 scripted demonstrations, 30 epochs = 300k env steps), on 100 held-out episodes:
# on the arm within the Panda's limits seeds 0, 1, 2 0.78, 0.84, 0.70 (median 0.78: the goal of
# 0.90 is not met; 18-29 min), with half the training episodes starting held as well
# (grasp_start_fraction 0.5) seeds 0, 1 0.83, 0.83, no better (with the averaged weights as well:
# pick_and_place_demos_grasp_start below); on the arm before the limits seeds 0, 1, 2 0.90, 0.93,
# 0.86 (29-35 min of training), against 0.4 test success after 910k without demonstrations.
# docs/results holds the runs.
pick_and_place_demos: &pick_and_place_demos
  <<: *object_tasks
  demo_batch_size: 128
  bc_weight: 1000.0
  q_filter: true

# pick_and_place_demos with half the training episodes starting with the object held
# (grasp_start_fraction; test episodes never) and the test episodes acting with the averaged
# weights (averaged_policy: the target actor). Why: the policies from demonstrations grasp and
# lose the carry, and episodes that start held train the carry from the first epoch; the
# averaged weights were chosen on 300 validation episodes (seed 777), not on the held-out ones.
# Measured on the arm within the Panda's limits (`./grasp bench soft_her --arms
# rigid_grasp_start --seeds 0 1 2 --validate`: the cube, 100 demonstrations, 300k env steps, 2
# sim nodes, 100 held-out episodes), seeds 0, 1, 2: 0.94, 0.90, 0.89 held-out success (median
# 0.90, the goal), in 41, 40 and 33 min of training; with the latest weights 0.88, 0.83, 0.80;
# validation 0.90, 0.88, 0.89 averaged against 0.91, 0.86, 0.85 latest.
# docs/experiments/pick_and_place_demos.md.
pick_and_place_demos_grasp_start: &pick_and_place_demos_grasp_start
  <<: *pick_and_place_demos
  grasp_start_fraction: 0.5
  averaged_policy: true

# Soft fruit (the sim node's soft_object) from demonstrations of the scripted expert holding it
# (`./grasp demonstrate --task soft_pick_and_place`, then `train ... demos:=[BAG]`):
# pick_and_place_demos_grasp_start, that is pick_and_place_demos with half the training episodes starting with the fruit held at the
# middle of its band (grasp_start_fraction; test episodes never), and the test episodes acting
# with the averaged weights (averaged_policy). Why: the policies learnt from demonstrations grasp
# the fruit and lose the carry (held to the end but short of the goal 18-24 % of held-out
# episodes, held then lost 10-17 %), and episodes that start held train the carry from the first
# epoch; the averaged weights were chosen on 300 validation episodes (seed 777: 0.90, 0.72, 0.91
# against the latest weights' 0.81, 0.59, 0.73). Measured (bench soft_her, ripe tomato, 100
# demonstrations, 300k env steps, 2 sim nodes, 100 held-out episodes), seeds 0, 1, 2: 0.90,
# 0.71, 0.85 (median 0.85) held-out success, 3, 6, 5 % bruised; with the latest weights 0.88,
# 0.67, 0.73, 1, 2, 5 %; without grasp starts (pick_and_place_demos, latest weights) 0.58, 0.60,
# 0.57, 3, 3, 5 %. The goal (0.90, 2 % bruised) is missed. docs/experiments/soft_her.md.
# Without --demos it trains as pick_and_place does (from scratch, with grasp starts). The same
# setting as pick_and_place_demos_grasp_start, named for the soft task.
soft_pick_and_place:
  <<: *pick_and_place_demos_grasp_start
