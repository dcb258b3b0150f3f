task: hole_insert
seed: 100
n_seeds: 1
batch: 256
iterations: 40
fit_to: desired
chunk: null
shard: false
out: results/cpu_mi_fresh_reference
label: reward_em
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
  min_std: 0.01
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  weights: reps
run_id: 8f73be0b82e34952ab3f66e16c726f6a
