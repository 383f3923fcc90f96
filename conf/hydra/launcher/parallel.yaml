# Local parallel sweeps (hydra-joblib-launcher): one process per job. Each job runs MuJoCo on env.num_threads
# threads, so keep n_jobs x env.num_threads <= cores (e.g. -m ... env.num_threads=1 on 2 cores).
defaults:
  - joblib
n_jobs: 2
backend: loky
