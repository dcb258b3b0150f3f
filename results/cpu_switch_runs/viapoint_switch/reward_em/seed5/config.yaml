task: viapoint_switch
seed: 5
n_seeds: 1
batch: 256
iterations: 60
fit_to: desired
chunk: null
shard: false
out: results/cpu_switch_runs
label: reward_em
overwrite: false
checkpoint_every: 10
progress: false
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
run_id: 47163709f88240f79131a1be01676fbc
