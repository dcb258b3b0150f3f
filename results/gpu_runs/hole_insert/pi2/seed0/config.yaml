task: hole_insert
seed: 0
n_seeds: 1
batch: 4096
iterations: 100
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
label: pi2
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
  h: 10.0
run_id: 898e9a11ab774926a9fd205bb9985b1f
