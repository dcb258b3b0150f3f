task: reach7
seed: 1
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/evo_cpu_runs
label: evosax-sep_cma_es
overwrite: false
checkpoint_every: 10
progress: false
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: evosax
  min_std: 0.01
  strategy: sep_cma_es
  std_init: 1.0
  lr: auto
  elite_ratio: auto
  mutation_std: auto
