# A training sweep on Ray Tune: `rs-gym-train --sweep docs/ray/sweep.yml` (a local Ray
# instance) or `... --ray-address auto` (a running cluster, see cluster.yaml). Every
# combination of the grid_search lists is one trial: here 2 x 3 = 6 PPO runs on the truck
# obstruction, with and without risk shadowing; then every trial's final model and the two
# Risk Maps references are evaluated on the same 20 randomized episodes. Rerun the same
# command to resume an interrupted sweep. Keys: see policies/sb3/sweep.py.
name: truck-obstruction-ppo
storage_path: runs/sweeps
param_space:                      # train.py's settings (TrainArgs fields)
  algo: ppo
  env: intersection
  scenarios: truck_obstruction
  randomize: true
  shadowing: {grid_search: [false, true]}
  seed: {grid_search: [0, 1, 2]}
  timesteps: 100000
  eval_freq: 10000
  eval_episodes: 10
  checkpoint_freq: 10000          # what a killed trial resumes from
  hp:
    learning_rate: 3.0e-4
resources_per_trial: {cpu: 1}
max_concurrent_trials: 0          # 0: as many as the cluster's CPUs allow
max_failures: 1                   # restart a crashed trial once (it continues its run folder)
evaluate:
  episodes: 20
  seed: 0
  randomize: true
  policies: [risk-maps, risk-maps-shadowing]
