# TD3 hyperparameters (stable-baselines3), keyed by gymnasium id, rl-baselines3-zoo style.
# An env's values are `default:` updated with its own section, then with `--hp key=value`.
# Plain YAML values only; keys are TD3's constructor arguments (unknown keys are an error),
# plus `action_noise_std`: std of the Gaussian exploration noise on the action in [-1, 1].
default:
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  policy_delay: 2
  target_policy_noise: 0.2
  target_noise_clip: 0.5
  action_noise_std: 0.1
  policy_kwargs: {net_arch: [256, 256]}

rs_gym/intersection-v0:
  learning_starts: 1000

rs_gym/following-v0:
  gamma: 0.995
