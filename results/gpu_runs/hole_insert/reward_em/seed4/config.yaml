task: hole_insert
seed: 4
n_seeds: 1
batch: 4096
iterations: 100
fit_to: desired
chunk: null
shard: false
out: /tmp/runs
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
run_id: 1d3aaf47fe624584a07e2c969581223c
