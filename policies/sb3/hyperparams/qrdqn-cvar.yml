# Risk-averse QR-DQN hyperparameters (policies.sb3.risk_averse.CVaRQRDQN), keyed by gymnasium id, rl-baselines3-zoo style.
# An env's values are `default:` updated with its own section, then with `--hp key=value`.
# Plain YAML values only; keys are QRDQN's constructor arguments (unknown keys are an error).
#
# QR-DQN (Dabney et al. 2018) learns quantiles of the return instead of its mean; the greedy
# action is the one with the best mean over the quantiles. Where an action's outcome is
# bimodal (cross the junction now: arrive, or collide), a mean-only DQN that bootstraps from
# the max over noisy estimates tends to overrate it; the quantile loss is the usual remedy.
# Every value is qrdqn.yml's, plus the policy keyword cvar_alpha: the actions (acting and the
# bootstrap target's next action) are ranked by the mean of the lowest 25 % of their return
# quantiles instead of the mean of all (cvar_alpha 1 is QR-DQN). 0.25 is a common CVaR level
# in risk-sensitive RL, not tuned here.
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
  max_grad_norm: 10
  policy_kwargs: {net_arch: [256, 256], n_quantiles: 50, cvar_alpha: 0.25}

# The RL task: 1 Hz decisions, at most 40 per episode (`train.py --env dense-v1`).
rs_gym/intersection-dense-v1:
  gamma: 0.95

# Stock highway-env intersection (1 Hz decisions, 13 s episodes), as above.
intersection-v0:
  gamma: 0.95
