algo: dqn
extractor: attention
env: rs_gym/intersection-dense-v1
scenarios: [left]
randomize: true
shadowing: false
blank: filtered
shadowing_config: {horizon: 8.0, dt: 0.1, d_thr: 1.0, margin: 0.0, rear_end: follower,
  behaviour: null, expiring_shadows: false}
env_options: {flow_rate: light}
ego_hypotheses: true
timesteps: 150000
seed: 1
n_envs: 1
device: cpu
hp: {}
hyperparams_file: null
runs_dir: experiments/dense_v1/runs
eval_freq: 5000
eval_episodes: 20
checkpoint_freq: 10000
torch_threads: 1
progress_bar: false
verbose: 0
env_config: {observation_flatten: false, flow_rate: light}
