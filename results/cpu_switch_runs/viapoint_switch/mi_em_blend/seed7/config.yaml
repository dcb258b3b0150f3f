task: viapoint_switch
seed: 7
n_seeds: 1
batch: 256
iterations: 60
fit_to: desired
chunk: null
shard: false
out: results/cpu_switch_runs
label: mi_em_blend
overwrite: false
checkpoint_every: 10
progress: false
debug: false
mi:
  n_bins: auto
  miller_madow: false
method:
  name: mi_em_blend
  min_std: 0.01
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  relevance: mi
  debias: true
run_id: 357b2ef4af47418998cb1331542f460b
