task: hole_insert
seed: 3
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_runs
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
run_id: 224ade7acf2f4c5da756a8ee4fd0593c
