# PPO hyperparameters (stable-baselines3), keyed by gymnasium id, rl-baselines3-zoo style.
# An env's values are `default:` updated with its own section, then with `--hp key=value`.
# Plain YAML values only; keys are PPO's constructor arguments (unknown keys are an error).
# n_steps is per env: a rollout holds n_steps * n_envs transitions.
default:
  policy: MlpPolicy
  n_steps: 1024
  batch_size: 64
  n_epochs: 10
  learning_rate: 3.0e-4
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # log_std_init -1 (exploration std 0.37 on the [-1, 1] action): with SB3's default std of
  # 1, the clipped noise mapped onto (-6, +3) m/s^2 brakes on average, the exploring ego stops
  # short of the goal and PPO settles on standing still (goal rate 0 from 25k steps on in
  # runs of 102k and 233k steps on randomized truck_obstruction, plain and shadowing alike).
  policy_kwargs: {net_arch: [64, 64], activation_fn: tanh, log_std_init: -1.0}

# 10 Hz decisions, episodes of at most 200 steps (20 s): gamma 0.99 looks ~10 s ahead.
rs_gym/intersection-v0:
  n_steps: 1024

# 30 s episodes on the road (300 steps at 10 Hz).
rs_gym/following-v0:
  n_steps: 1024
  gamma: 0.995

# Stock highway-env intersection (`train.py --env intersection-v0`, the env's own default
# config: 1 Hz decisions, 13 s episodes). highway-env ships no PPO settings for it (its
# intersection baseline is DQN with social attention, rl-agents); these are those of its one
# SB3 PPO script, scripts/sb3_highway_ppo.py (highway-fast-v0: 6 envs x n_steps 128 = 768
# transitions a rollout, batch 64, 10 epochs, lr 5e-4, gamma 0.8, pi/vf [256, 256]), with
# n_steps 768 so that one env collects the same rollout. docs/rl/stock.md.
intersection-v0:
  n_steps: 768
  batch_size: 64
  n_epochs: 10
  learning_rate: 5.0e-4
  gamma: 0.8
  policy_kwargs: {net_arch: {pi: [256, 256], vf: [256, 256]}}
