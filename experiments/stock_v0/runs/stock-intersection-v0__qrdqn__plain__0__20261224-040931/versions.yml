{git_commit: 6b51ecaaa72a32673f9f2cfc5d1e974465a89efd, git_dirty: true, rs_gym: 0.1.0,
  python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6}
