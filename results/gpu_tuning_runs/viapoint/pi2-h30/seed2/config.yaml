task: viapoint
seed: 2
n_seeds: 1
batch: 4096
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
label: pi2-h30
overwrite: false
checkpoint_every: 10
keep_checkpoints: false
progress: false
log: none
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: pi2
  min_std: 0.01
  h: 30.0
run_id: e3d6cd86ac964d148a454d4e5e4b15b0
