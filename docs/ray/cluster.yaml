# An example Ray cluster for rs-gym (Ray's cluster launcher: `ray up`), on machines you
# already have (provider "local": a head and workers reachable by SSH). For a cloud, swap
# the provider section for Ray's aws / gcp / azure one; the rest stays.
#
#   ray up docs/ray/cluster.yaml               # from the checkout's root: syncs it, installs
#   ray exec docs/ray/cluster.yaml 'cd ~/rs-gym && rs-gym-evaluate --backend ray \
#       --ray-address auto --randomize --episodes 100 --out results/randomized'
#   ray exec docs/ray/cluster.yaml 'cd ~/rs-gym && rs-gym-train --sweep docs/ray/sweep.yml \
#       --ray-address auto'
#   ray rsync-down docs/ray/cluster.yaml '~/rs-gym/results' results   # fetch the outputs
#   ray down docs/ray/cluster.yaml
#
# Sweeps need storage every node sees at the same path (Ray Tune's rule for multi-node
# runs, and the trials' run folders are loaded by the evaluation tasks on any node): mount
# a shared filesystem (NFS, ...) on every node and point the sweep file's storage_path at
# it, e.g. /shared/rs-gym/sweeps. Evaluation alone needs none, except for sb3:RUN_DIR
# policies (the run folder must be at the same path on every node).
cluster_name: rs-gym

provider:
  type: local
  head_ip: 10.0.0.10                          # replace with your machines
  worker_ips: [10.0.0.11, 10.0.0.12]

auth:
  ssh_user: ubuntu
  ssh_private_key: ~/.ssh/id_ed25519

max_workers: 2                                # the local provider uses every worker_ip
upscaling_speed: 1.0
idle_timeout_minutes: 5

# The checkout, synced to every node (relative to where `ray up` runs: the checkout root).
file_mounts:
  ~/rs-gym: .
rsync_exclude:
  - runs
  - results
  - "**/__pycache__"
  - "*.egg-info"
  - .git

# Every node needs rs-gym with the same Ray version as the driver (the [ray] extra pins it);
# pyproject's torch pin keeps pip on the CPU build.
setup_commands:
  - python3 -m pip install -q -e "$HOME/rs-gym[ray]"

head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --autoscaling-config=~/ray_bootstrap_config.yaml

worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379
