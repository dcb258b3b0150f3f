hydra:
  run:
    dir: .
  sweep:
    dir: /work/main/results/cpu_mi_fresh_reference
    subdir: .
  launcher:
    _target_: hydra._internal.core_plugins.basic_launcher.BasicLauncher
  sweeper:
    _target_: hydra._internal.core_plugins.basic_sweeper.BasicSweeper
    max_batch_size: null
    params: null
  help:
    app_name: ${hydra.job.name}
    header: '${hydra.help.app_name} is powered by Hydra.

      '
    footer: 'Powered by Hydra (https://hydra.cc)

      Use --hydra-help to view Hydra specific help

      '
    template: '${hydra.help.header}

      == Configuration groups ==

      Compose your configuration from those groups (group=option)


      $APP_CONFIG_GROUPS


      == Config ==

      Override anything in the config (foo.bar=value)


      $CONFIG


      ${hydra.help.footer}

      '
  hydra_help:
    template: 'Hydra (${hydra.runtime.version})

      See https://hydra.cc for more info.


      == Flags ==

      $FLAGS_HELP


      == Configuration groups ==

      Compose your configuration from those groups (For example, append hydra/job_logging=disabled
      to command line)


      $HYDRA_CONFIG_GROUPS


      Use ''--cfg hydra'' to Show the Hydra config.

      '
    hydra_help: ???
  hydra_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  job_logging:
    version: 1
    root: null
    disable_existing_loggers: false
  env: {}
  mode: MULTIRUN
  searchpath: []
  callbacks: {}
  output_subdir: null
  overrides:
    hydra:
    - hydra.mode=MULTIRUN
    task:
    - task=hole_insert
    - method=reward_em
    - label=reward_em
    - seed=100,101,102,103,104
    - n_seeds=1
    - batch=256
    - iterations=40
    - out=results/cpu_mi_fresh_reference
    - progress=false
  job:
    name: cli
    chdir: false
    override_dirname: batch=256,iterations=40,label=reward_em,method=reward_em,n_seeds=1,out=results/cpu_mi_fresh_reference,progress=false,seed=100,101,102,103,104,task=hole_insert
    id: ???
    num: ???
    config_name: config
    env_set: {}
    env_copy: []
    config:
      override_dirname:
        kv_sep: '='
        item_sep: ','
        exclude_keys: []
  runtime:
    version: 1.3.8
    version_base: '1.3'
    cwd: /work/main
    config_sources:
    - path: hydra.conf
      schema: pkg
      provider: hydra
    - path: mjx_mips.experiment
      schema: pkg
      provider: main
    - path: ''
      schema: structured
      provider: schema
    output_dir: ???
    choices:
      method: reward_em
      hydra/env: default
      hydra/callbacks: null
      hydra/job_logging: none
      hydra/hydra_logging: none
      hydra/hydra_help: default
      hydra/help: default
      hydra/sweeper: basic
      hydra/launcher: basic
      hydra/output: default
  verbose: false
task: hole_insert
seed: 0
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
  min_std: 0.01
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  weights: reps
