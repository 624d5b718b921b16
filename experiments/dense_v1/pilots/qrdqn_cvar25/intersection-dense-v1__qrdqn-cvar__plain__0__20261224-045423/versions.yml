{git_commit: 4e53f10d493ff857549025e35fff538c83bb9706, git_dirty: true, rs_gym: 0.1.0,
  python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6}
