algo: qrdqn
extractor: attention
env: intersection-v0
scenarios: []
randomize: false
shadowing: false
blank: filtered
shadowing_config: {horizon: 8.0, dt: 0.1, d_thr: 1.0, margin: 0.5, rear_end: follower,
  expiring_shadows: true}
env_options: {}
ego_hypotheses: true
timesteps: 60000
seed: 0
n_envs: 1
device: cpu
hp: {n_steps: 3, buffer_size: 100000}
hyperparams_file: null
runs_dir: experiments/stock_v0/runs
eval_freq: 5000
eval_episodes: 20
checkpoint_freq: 10000
torch_threads: 1
progress_bar: false
verbose: 0
env_config: {}
