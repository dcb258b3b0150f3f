task: viapoint_switch
seed: 5
n_seeds: 1
batch: 256
iterations: 60
fit_to: desired
chunk: null
shard: false
out: results/cpu_switch_runs
label: pi2
overwrite: false
checkpoint_every: 10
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
run_id: 735bfb24258a495298736db7566da06a
