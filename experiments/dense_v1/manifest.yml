runs:
- arm: plain
  seed: 0
  folder: runs/intersection-dense-v1__dqn__plain__0__20261224-010807
  finished: true
  steps: 150000
  target_steps: 150000
  command: python train.py --env rs_gym/intersection-dense-v1 --algo dqn --extractor attention --scenario left --randomize --env-options flow_rate=light --timesteps 150000 --seed 0 --eval-freq 5000 --eval-episodes 20 --checkpoint-freq 10000 --torch-threads 1
  commit: 191becaec5206cb08355f4825881cee9aa3f8ab9 (dirty)
  versions:
    rs_gym: 0.1.0
    python: 3.11.7
    stable_baselines3: 2.9.2
    torch: 2.13.0+cpu
    gymnasium: 1.4.0
    numpy: 2.4.6
- arm: plain
  seed: 1
  folder: runs/intersection-dense-v1__dqn__plain__1__20261224-010807
  finished: true
  steps: 150000
  target_steps: 150000
  command: python train.py --env rs_gym/intersection-dense-v1 --algo dqn --extractor attention --scenario left --randomize --env-options flow_rate=light --timesteps 150000 --seed 1 --eval-freq 5000 --eval-episodes 20 --checkpoint-freq 10000 --torch-threads 1
  commit: 191becaec5206cb08355f4825881cee9aa3f8ab9 (dirty)
  versions:
    rs_gym: 0.1.0
    python: 3.11.7
    stable_baselines3: 2.9.2
    torch: 2.13.0+cpu
    gymnasium: 1.4.0
    numpy: 2.4.6
