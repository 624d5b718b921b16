batch_size: 64
buffer_size: 100000
exploration_final_eps: 0.05
exploration_fraction: 0.15
exploration_initial_eps: 1.0
gamma: 0.99
gradient_steps: 1
learning_rate: 0.0005
learning_starts: 200
max_grad_norm: 10
n_steps: 3
policy: MlpPolicy
policy_kwargs:
  net_arch: [256, 256]
  n_quantiles: 50
target_update_interval: 512
train_freq: 1
