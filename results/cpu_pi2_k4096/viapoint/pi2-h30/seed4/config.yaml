task: viapoint
seed: 4
n_seeds: 1
batch: 4096
iterations: 100
fit_to: desired
chunk: null
shard: false
out: /tmp/pi2k5
label: pi2-h30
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
  h: 30.0
