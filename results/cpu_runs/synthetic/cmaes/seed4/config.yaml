task: synthetic
seed: 4
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /work/cpu_sweep/runs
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
