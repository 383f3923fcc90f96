# Cluster sweeps (hydra-submitit-launcher): one SLURM job per Hydra job, e.g.
#   python -m legged_design.stages.train -m hydra/launcher=slurm seed=0,1,2 'name=seed${seed}'
defaults:
  - submitit_slurm
timeout_min: 240
cpus_per_task: 16
gpus_per_node: 0
tasks_per_node: 1
mem_gb: 32
nodes: 1
partition: null
array_parallelism: 32
