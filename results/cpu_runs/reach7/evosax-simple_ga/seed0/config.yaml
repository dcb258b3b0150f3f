task: reach7
seed: 0
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/evo_cpu_runs
label: evosax-simple_ga
overwrite: false
checkpoint_every: 10
progress: false
log: none
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: evosax
  min_std: 0.01
  strategy: simple_ga
  std_init: 1.0
  lr: auto
  elite_ratio: auto
  mutation_std: auto
run_id: 29c88155c0774be28b1da39c2e95baf9
