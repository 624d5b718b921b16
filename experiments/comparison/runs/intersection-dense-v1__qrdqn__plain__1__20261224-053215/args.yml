algo: qrdqn
extractor: attention
env: rs_gym/intersection-dense-v1
scenarios: [left]
randomize: true
shadowing: false
blank: filtered
shadowing_config:
  horizon: 8.0
  dt: 0.1
  d_thr: 1.0
  margin: 0.0
  rear_end: follower
  behaviour: {pull_away: 2.0, pull_away_speed: 3.0, brake: 0.0, speed_up: 1.0, speed_gain: 2.0,
    stopped: 0.5, queued_only: true, queue_gap: 10.0, keep_acceleration: true, keep_speed: 12.0,
    keep_min: 0.2, free_pull_away: 2.0, speed_up_blocks: false, top_speed: null}
  expiring_shadows: true
env_options: {flow_rate: light, observation_turns: true}
ego_hypotheses: true
timesteps: 100000
seed: 1
n_envs: 1
device: cpu
hp: {n_steps: 3, buffer_size: 100000, gamma: 0.99}
hyperparams_file: null
runs_dir: experiments/comparison/runs
eval_freq: 5000
eval_episodes: 20
checkpoint_freq: 10000
torch_threads: 1
progress_bar: false
verbose: 0
env_config: {observation_flatten: false, flow_rate: light, observation_turns: true}
