task: reach7
seed: 0
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_tuning_runs
label: cmaes-std_init1.0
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
  std_init: 1.0
run_id: 92f835b2d43340c780bd40e0019953c7
