task: viapoint
seed: 2
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /work/cpu_sweep/runs
label: pi2
overwrite: false
checkpoint_every: 10
progress: false
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: pi2
  min_std: 0.01
  h: 10.0
