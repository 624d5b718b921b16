{git_commit: d97298dc5b3e556cdb3f7012fe3ceb875a11e435, git_dirty: true, rs_gym: 0.1.0,
  python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6}
