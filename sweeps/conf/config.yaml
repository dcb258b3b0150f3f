# Composition of `python sweeps/run.py`. The settings themselves, with their defaults, help and
# checks, are dataclasses (mjx_mips/experiment/config.py: RunSettings; mjx_mips/mi.py: MISettings;
# mjx_mips/methods/<name>.py: each method's Params), registered with Hydra's ConfigStore as
# "schema" and the group "method". `python sweeps/run.py --cfg job` prints them all.
defaults:
  - schema
  - method: mi_em
  - _self_
  - override hydra/job_logging: disabled
  - override hydra/hydra_logging: disabled

hydra:
  run:
    dir: .
  sweep:
    dir: ${out}      # Hydra records the sweep in <out>/multirun.yaml
    subdir: .
  output_subdir: null
  job:
    chdir: false
