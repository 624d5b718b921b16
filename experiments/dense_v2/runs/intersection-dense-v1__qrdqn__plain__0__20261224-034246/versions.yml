{git_commit: 0be6c5a5dc9a8f2f37e7fa7217ec53bee7ca60ea, git_dirty: true, rs_gym: 0.1.0,
  python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6}
