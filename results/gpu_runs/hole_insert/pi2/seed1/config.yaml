task: hole_insert
seed: 1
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
run_id: 00a44cea2bc843a9899aecc9ef7446f3
