hydra:
  run:
    dir: .
  sweep:
    dir: /work/main/results/cpu_mi_switch_runs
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
    - task=viapoint_switch50
    - method=mi_em_mix
    - method.relevance=constant
    - method.e_const=0.75
    - label=mi_em_mix-const0.75
    - seed=0,1,2,3,4,5,6,7,8,9
    - n_seeds=1
    - batch=256
    - iterations=80
    - out=results/cpu_mi_switch_runs
    - progress=false
    - keep_checkpoints=true
  job:
    name: cli
    chdir: false
    override_dirname: batch=256,iterations=80,keep_checkpoints=true,label=mi_em_mix-const0.75,method.e_const=0.75,method.relevance=constant,method=mi_em_mix,n_seeds=1,out=results/cpu_mi_switch_runs,progress=false,seed=0,1,2,3,4,5,6,7,8,9,task=viapoint_switch50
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
      method: mi_em_mix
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
task: viapoint_switch50
seed: 0
n_seeds: 1
batch: 256
iterations: 80
fit_to: desired
chunk: null
shard: false
out: results/cpu_mi_switch_runs
label: mi_em_mix-const0.75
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
  min_std: 0.01
  epsilon: 0.5
  estep: trajectory
  em_iters: 1
  min_obs_std: 0.001
  relevance: constant
  debias: true
  memory: max
  e_const: 0.75
  per_weight: mean
