task: viapoint_switch
seed: 1
n_seeds: 1
batch: 256
iterations: 60
fit_to: desired
chunk: null
shard: false
out: results/cpu_mi_switch_runs
label: reward_em-min_std0.03
overwrite: false
checkpoint_every: 10
keep_checkpoints: true
progress: false
log: none
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: reward_em
  min_std: 0.03
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  weights: reps
run_id: b93db8a49b0e42c799028deb4d88321f
