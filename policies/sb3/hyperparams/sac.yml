# SAC hyperparameters (stable-baselines3), keyed by gymnasium id, rl-baselines3-zoo style.
# An env's values are `default:` updated with its own section, then with `--hp key=value`.
# Plain YAML values only; keys are SAC's constructor arguments (unknown keys are an error),
# plus `action_noise_std` (Gaussian exploration noise, off by default for SAC).
default:
  policy: MlpPolicy
  learning_rate: 3.0e-4
  buffer_size: 200000
  learning_starts: 1000
  batch_size: 256
  tau: 0.005
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  ent_coef: auto
  policy_kwargs: {net_arch: [256, 256]}

rs_gym/intersection-v0:
  learning_starts: 1000

rs_gym/following-v0:
  gamma: 0.995
