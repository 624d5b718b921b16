runs:
- arm: plain
  seed: 0
  folder: runs/intersection-dense-v1__qrdqn__plain__0__20261224-034246
  finished: true
  steps: 100000
  target_steps: 100000
  command: python train.py --env rs_gym/intersection-dense-v1 --algo qrdqn --extractor attention --scenario left --randomize --env-options flow_rate=light observation_turns=True --hp n_steps=3 buffer_size=100000 --timesteps 100000 --seed 0 --eval-freq 5000 --eval-episodes 20 --checkpoint-freq 10000 --torch-threads 1
  commit: 0be6c5a5dc9a8f2f37e7fa7217ec53bee7ca60ea (dirty)
  versions:
    rs_gym: 0.1.0
    python: 3.11.7
    stable_baselines3: 2.9.2
    torch: 2.13.0+cpu
    gymnasium: 1.4.0
    numpy: 2.4.6
