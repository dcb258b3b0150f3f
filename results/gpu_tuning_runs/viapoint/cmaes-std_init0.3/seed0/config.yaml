task: viapoint
seed: 0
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
run_id: bce04ffc75eb4259b8af2efebf57b2a3
