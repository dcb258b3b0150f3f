task: viapoint
seed: 0
n_seeds: 1
batch: 4096
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
label: pi2-h3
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
  h: 3.0
run_id: d04c7b40da4540daa1c72c920e169d79
