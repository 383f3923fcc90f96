# Root configuration of every stage (python -m legged_design.<stage>). Schemas: legged_design/config/schema.py.
defaults:
  - base_config
  - robot: bolt
  - env: default
  - env/observations: default
  - control: P
  - rewards: pbrs
  - train: ppo
  - design: default
  - preset: quick
  - optional local: default
  - _self_

name: default
run_dir: runs/${name}
seed: 0

hydra:
  run:
    dir: ${run_dir}
  sweep:
    dir: runs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${hydra.job.override_dirname}
  output_subdir: .hydra/${hydra.job.name}
  job:
    chdir: false
