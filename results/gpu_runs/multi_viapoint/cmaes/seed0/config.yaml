task: multi_viapoint
seed: 0
n_seeds: 1
batch: 4096
iterations: 100
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
label: cmaes
overwrite: false
checkpoint_every: 10
progress: false
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: cmaes
  min_std: 0.01
  std_init: 1.0
