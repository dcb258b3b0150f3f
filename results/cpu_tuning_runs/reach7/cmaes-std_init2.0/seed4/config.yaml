task: reach7
seed: 4
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_tuning_runs
label: cmaes-std_init2.0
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
  name: cmaes
  min_std: 0.01
  std_init: 2.0
run_id: 209c126e56e241368c64b2a4bd9d4cea
