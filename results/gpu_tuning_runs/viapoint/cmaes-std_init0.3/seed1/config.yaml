task: viapoint
seed: 1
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
run_id: cee72bb8fbcd4bb79d1cb57a0fbe444b
