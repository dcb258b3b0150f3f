task: viapoint
seed: 2
n_seeds: 1
batch: 4096
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
label: cmaes-std_init0.3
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
  std_init: 0.3
run_id: a9a4bc62bc0346b183ac5dd4da570119
