task: viapoint_switch100
seed: 4
n_seeds: 1
batch: 256
iterations: 200
fit_to: desired
chunk: null
shard: false
out: results/cpu_switch_runs_long
label: pi2
overwrite: false
checkpoint_every: 10
keep_checkpoints: true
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
run_id: ba2b3cdf5e2a4490a2087625175a0681
