task: viapoint_switch
seed: 8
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
run_id: e7df9deb123e4c5e8a04e8331a4d18cb
