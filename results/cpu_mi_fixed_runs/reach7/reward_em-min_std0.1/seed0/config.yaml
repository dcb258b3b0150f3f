task: reach7
seed: 0
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_mi_fixed_runs
label: reward_em-min_std0.1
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
  name: reward_em
  min_std: 0.1
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  weights: reps
run_id: 67d3207ec58c4dcba12ed559e8de0de8
