# DQN hyperparameters (stable-baselines3), keyed by gymnasium id, rl-baselines3-zoo style.
# An env's values are `default:` updated with its own section, then with `--hp key=value`.
# Plain YAML values only; keys are DQN's constructor arguments (unknown keys are an error).
# DQN needs a discrete action space: rs_gym/intersection-dense-v1 (target speeds) or a stock
# highway-env env (DiscreteMetaAction). exploration_fraction is a fraction of --timesteps
# (SB3's linear epsilon schedule from exploration_initial_eps to exploration_final_eps).
#
# The default section follows highway-env's intersection baseline, rl-agents' DQN with
# ego-attention (Leurent & Mercat 2019; configs/IntersectionEnv): gamma 0.95 at 1 Hz
# decisions (about 20 s ahead), a replay memory of 15,000 transitions, batches of 64, Adam
# with learning rate 5e-4, the target network updated every 512 steps, epsilon-greedy down
# to 0.05 (rl-agents: exponential with tau 15,000 steps; here linear over 15 % of the run,
# 15,000 steps of a 100k run). SB3's DQN is not double DQN (rl-agents' is). The head on top
# of the features: 256 x 256 (highway-env's scripts/sb3_highway_dqn.py).
default:
  policy: MlpPolicy
  learning_rate: 5.0e-4
  buffer_size: 15000
  learning_starts: 200
  batch_size: 64
  gamma: 0.95
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 512
  exploration_fraction: 0.15
  exploration_initial_eps: 1.0
  exploration_final_eps: 0.05
  policy_kwargs: {net_arch: [256, 256]}

# The RL task: 1 Hz decisions, at most 40 per episode (`train.py --env dense-v1`).
rs_gym/intersection-dense-v1:
  gamma: 0.95

# Stock highway-env intersection (1 Hz decisions, 13 s episodes), as above.
intersection-v0:
  gamma: 0.95
