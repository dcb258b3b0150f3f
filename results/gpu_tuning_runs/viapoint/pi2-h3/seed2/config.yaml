task: viapoint
seed: 2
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
run_id: 3e44ed64d90144cdb5dc85d2eab138a1
