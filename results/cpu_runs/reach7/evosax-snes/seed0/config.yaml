task: reach7
seed: 0
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: /tmp/evo_cpu_runs
label: evosax-snes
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
  strategy: snes
  std_init: 1.0
  lr: auto
  elite_ratio: auto
  mutation_std: auto
run_id: 4144a91fd0f24e67a1818daee9da7d66
