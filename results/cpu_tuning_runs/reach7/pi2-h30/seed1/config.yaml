task: reach7
seed: 1
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_tuning_runs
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
run_id: b2aa22ab31b64e19b377cc9b91e8ff93
