# legged_design: one target per pipeline stage. Every target creates the virtual environment when missing.
# Variables: NAME (run name, outputs in runs/$(NAME)/), ROBOT (bolt | go1 | a conf/robot/<name>.yaml of yours), PRESET (quick | paper | tiny), ARGS (extra Hydra overrides;
# for benchmarks, extra flags), SIM (simulation backend: mujoco_batch | warp; sim.backend), EXTRAS (optional
# dependencies installed with the project: dev,warp; drop warp to leave MuJoCo Warp out), TORCH (the torch
# requirement installed first) and TORCH_INDEX (the index it comes from; empty: pip's configured index, which on
# PyPI serves a CUDA build for Linux: https://download.pytorch.org/whl/cpu gives the CPU wheel, .../whl/cu128 a
# CUDA 12.8 build). compare-optimizers also takes METHODS, SEEDS and BUDGET; headline takes HEADLINE_SEEDS and HEADLINE_VARIANTS;
# gpu-check takes DEVICE (cuda:0; cpu: the shrunk check the tests run); gpu-wheelhouse takes GPU_PYTHON (the GPU
# machine's Python, 3.12) and GPU_WHEELHOUSE (its folder, build/gpu_wheelhouse); long takes LONG_NAME, BASE,
# LONG_ITERATIONS, LONG_SEEDS, LONG_VARIANTS and LONG_EVERY.
PYTHON ?= python3
VENV ?= .venv
TORCH ?= torch==2.13.0
TORCH_INDEX ?=
NAME ?= default
ROBOT ?= bolt
PRESET ?= quick
SIM ?= mujoco_batch
EXTRAS ?= dev,warp
ARGS ?=
METHODS ?= composite composite_fb saas gp random grid
SEEDS ?= 5
BUDGET ?= 40
HEADLINE_SEEDS ?= [0,1,2,3,4]
HEADLINE_VARIANTS ?= [pea,baseline,baseline_levels]
DEVICE ?= cuda:0
LONG_NAME ?= long
BASE ?= runs/$(NAME)
LONG_ITERATIONS ?= 1000
LONG_SEEDS ?= [0,1,2]
LONG_VARIANTS ?= [pea,baseline,baseline_levels]
LONG_EVERY ?= 100
GPU_CHECK_CPU := --device cpu --shrunk
GPU_PYTHON ?= 3.12
GPU_WHEELHOUSE ?= build/gpu_wheelhouse
TEST_WORKERS ?= 2
PY := $(VENV)/bin/python
RUN := $(PY) -m legged_design.stages
OVR := name=$(NAME) robot=$(ROBOT) preset=$(PRESET) sim.backend=$(SIM) $(ARGS)
LONG := name=$(LONG_NAME) robot=$(ROBOT) preset=$(PRESET) sim.backend=$(SIM) retrain.base_run=$(abspath $(BASE)) \
  retrain.max_iterations=$(LONG_ITERATIONS) "retrain.seeds=$(LONG_SEEDS)" "retrain.variants=$(LONG_VARIANTS)" \
  budget.every=$(LONG_EVERY) $(ARGS)
HEADLINE := "retrain.seeds=$(HEADLINE_SEEDS)" "retrain.variants=$(HEADLINE_VARIANTS)" velocity.num_envs=50 \
  payload.num_envs=50 cot.num_envs=50

.PHONY: help install test test-all test-slow golden lint bench bench-env bench-train gpu-check gpu-wheelhouse bench-objective compare-rewards train train-conditioned conditioned-map play eval-walk tensorboard \
        check-robot rollout optimize compare-optimizers bo-recovery retrain velocity cot payload headline-table budget statics closed-loop codesign-loop codesign report report-check pipeline headline long clean-runs

help:  ## list the targets
	@grep -E '^[a-zA-Z_-]+:.*## ' $(MAKEFILE_LIST) | awk -F':.*## ' '{printf "  %-20s %s\n", $$1, $$2}'

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --upgrade "pip>=24"
	$(VENV)/bin/pip install "$(TORCH)" $(if $(TORCH_INDEX),--index-url $(TORCH_INDEX))
	$(VENV)/bin/pip install -e ".[$(EXTRAS)]"

install: $(PY)  ## create .venv: $(TORCH) first (from TORCH_INDEX when set), then the project with the EXTRAS (dev, warp)

test: $(PY)  ## run the tests that are not slow (tiny configs, real MuJoCo / rsl_rl / BoTorch), on TEST_WORKERS processes
	$(PY) -m pytest -q -m "not slow" -n $(TEST_WORKERS)

test-all: $(PY)  ## the test suite including the slow end-to-end test
	$(PY) -m pytest -q

test-slow: $(PY)  ## only the slow tests (end-to-end pipeline, long BO runs)
	$(PY) -m pytest -q -m slow -n $(TEST_WORKERS)

golden: $(PY)  ## remake tests/golden/bolt_tiny.json: Bolt's tiny pipeline with the golden test's arguments, on this machine (runs/golden)
	rm -rf runs/golden
	$(PY) -m legged_design.stages.pipeline preset=tiny "design.masses=[3.0]" "rollout.masses=[0.0,3.0]" \
	  retrain.design_mass=3.0 run_dir=runs/golden
	$(PY) tests/golden_figures.py runs/golden tests/golden/bolt_tiny.json $$(git rev-parse --short HEAD)

lint: $(PY)  ## ruff
	$(VENV)/bin/ruff check legged_design tests benchmarks

bench: bench-env bench-objective  ## all benchmarks

bench-env: $(PY)  ## env vs raw batched physics vs naive loop, per backend (ARGS: --backend, --device, --num-envs) -> runs/bench/env.json
	$(PY) benchmarks/bench_env.py $(ARGS)

bench-train: $(PY)  ## PPO training throughput: collection and iteration env steps/s, learner share, ratio to raw physics (ARGS: --backend, --num-envs, --label) -> runs/bench/train.json
	$(PY) benchmarks/bench_train.py $(ARGS)

gpu-check: $(PY)  ## the GPU check in the venv, one 8-min budget: facts, warp equivalence, throughput at 4096 robots, paper preset 10 iterations, 1024/8192 and mujoco_batch rows -> runs/bench/gpu.json (each row as measured); DEVICE=cpu: shrunk, on warp's CPU device
	$(PY) benchmarks/gpu_check.py $(if $(filter cpu,$(DEVICE)),$(GPU_CHECK_CPU),--device $(DEVICE)) $(ARGS)

gpu-wheelhouse: $(PY)  ## the wheels a bare GPU machine lacks for the GPU check (Python GPU_PYTHON), split into copies of <= 64 MiB with manifest.json -> GPU_WHEELHOUSE (build/gpu_wheelhouse/); on the GPU machine: benchmarks/gpu_check.sh OUT_DIR
	$(PY) benchmarks/gpu_wheelhouse.py build --python-version $(GPU_PYTHON) --out $(GPU_WHEELHOUSE) $(ARGS)

bench-objective: $(PY)  ## batched design objective throughput (theta/s)
	$(PY) benchmarks/bench_objective.py

compare-rewards: $(PY)  ## PBRS vs baseline rewards, 3 seeds each -> runs/rewards_compare/rewards/
	$(PY) benchmarks/compare_rewards.py $(ARGS)

check-robot: $(PY)  ## validate ROBOT's description against its MJCF before any training (one line per problem, exit 2)
	$(RUN).check_robot robot=$(ROBOT) hydra.output_subdir=null hydra/job_logging=disabled hydra.run.dir=. $(ARGS)

train: $(PY)  ## stage 1: train a policy -> runs/$(NAME)/train/
	$(RUN).train $(OVR)

train-conditioned: $(PY)  ## one policy over the whole spring design box (design in its input) -> runs/$(NAME)/conditioned/
	$(RUN).train_conditioned $(OVR)

conditioned-map: $(PY)  ## the design-conditioned policy's falls, tracking and J over each group's (K, q0) -> runs/$(NAME)/eval/conditioned_map_mass_<m>.json
	$(RUN).conditioned_map $(OVR)

play: $(PY)  ## evaluate a trained policy, write a video, export ONNX + TorchScript
	$(RUN).play $(OVR)

eval-walk: $(PY)  ## walking quality (tracking, falls) -> runs/$(NAME)/train/eval.json
	$(RUN).play $(OVR) play.video=false play.export=false

tensorboard: $(PY)  ## serve TensorBoard on runs/
	$(VENV)/bin/tensorboard --logdir runs --bind_all

rollout: $(PY)  ## stage 2: record q, qd, tau at each added mass -> runs/$(NAME)/rollouts/
	$(RUN).rollout $(OVR)

optimize: $(PY)  ## stage 3: BO of the PEA parameters per mass -> runs/$(NAME)/design/
	$(RUN).optimize $(OVR)

compare-optimizers: $(PY)  ## BO surrogates vs grid vs random on the roll-out at the heaviest design mass of runs/$(NAME) (METHODS, SEEDS, BUDGET) -> runs/$(NAME)/design/compare.json
	$(PY) benchmarks/compare_optimizers.py --run runs/$(NAME) --out runs/$(NAME)/design \
	  --methods $(METHODS) --seeds $(SEEDS) --budget $(BUDGET) $(ARGS)

bo-recovery: $(PY)  ## does BO recover a known optimal spring (synthetic roll-out) in the quick budget?
	$(PY) benchmarks/bo_recovery.py $(ARGS)

retrain: $(PY)  ## stage 4: retrain with the optimal springs (control type S) -> runs/$(NAME)/retrain/
	$(RUN).retrain $(OVR)

velocity: $(PY)  ## maximum forward velocity, baseline vs PEA -> runs/$(NAME)/eval/velocity.json
	$(RUN).velocity $(OVR)

cot: $(PY)  ## cost of transport over velocities and masses -> runs/$(NAME)/eval/cot.json
	$(RUN).cot $(OVR)

payload: $(PY)  ## payload capacity of the retrained policies, PEA vs baseline -> runs/$(NAME)/eval/payload.json
	$(RUN).payload $(OVR)

headline-table: $(PY)  ## PEA against each no-spring variant and the base policy on capacity and maximum velocity, one table -> runs/$(NAME)/eval/headline_table.{json,md}
	$(RUN).headline_table $(OVR)

budget: $(PY)  ## capacity and maximum velocity of every kept retraining checkpoint against iterations, PEA vs each no-spring variant -> runs/$(NAME)/eval/budget.json
	$(RUN).budget $(OVR)

statics: $(PY)  ## least motor torque that holds a stance per added mass, no spring vs design -> runs/$(NAME)/eval/statics.json
	$(RUN).statics $(OVR)

codesign-loop: $(PY)  ## replay BO -> fine-tune with the design -> roll out with the spring -> replay BO, until the design settles -> runs/$(NAME)/codesign_loop/
	$(RUN).codesign_loop $(OVR)

codesign: $(PY)  ## replay BO vs closed-loop BO (conditioned policy) vs co-design loop, fine-tuned on held-out seeds -> runs/$(NAME)/codesign/compare.json
	$(RUN).codesign $(OVR)

closed-loop: $(PY)  ## J of the design in closed loop (unchanged and retrained policies) -> runs/$(NAME)/eval/
	$(RUN).closed_loop $(OVR)

report: $(PY)  ## figures and tables -> runs/$(NAME)/report/index.html
	$(RUN).report $(OVR)

report-check: $(PY)  ## render the report in headless Chromium (installed if missing) -> runs/$(NAME)/report/screenshot.png
	@$(PY) -m legged_design.analysis.browser runs/$(NAME)/report/index.html

pipeline: $(PY)  ## all stages into runs/$(NAME)/, skipping finished ones
	$(RUN).pipeline $(OVR)

headline: $(PY)  ## after pipeline: velocity, COT, payload and the headline table over HEADLINE_SEEDS seeds of HEADLINE_VARIANTS, 50 robots per cell (only new runs are trained and swept)
	$(RUN).retrain $(OVR) $(HEADLINE)
	$(RUN).velocity $(OVR) $(HEADLINE)
	$(RUN).cot $(OVR) $(HEADLINE)
	$(RUN).payload $(OVR) $(HEADLINE)
	$(RUN).headline_table $(OVR) $(HEADLINE)
	$(RUN).report $(OVR) $(HEADLINE)

long: $(PY)  ## after pipeline: LONG_VARIANTS x LONG_SEEDS retrained for LONG_ITERATIONS from BASE's policy and design (resumable), then the budget curves and their report -> runs/$(LONG_NAME)/eval/budget.{json,png}
	$(RUN).retrain $(LONG)
	$(RUN).budget $(LONG)
	$(RUN).report $(LONG)

# archive and restore take the run directory as RUN=runs/<name> (default runs/$(NAME)). RUN also names the stage
# runner above, so they read it only when it is given on the command line. ARCHIVE_ARGS: extra flags (--help).
FROM ?=
TO ?=
ARCHIVE_ARGS ?=
RUN_DIR = $(if $(filter command line,$(origin RUN)),$(RUN),runs/$(NAME))
.PHONY: archive restore

archive: $(PY)  ## a compact, self-describing archive of RUN (results, designs, selected checkpoints, provenance, checksums) -> TO/MANIFEST.json; ARCHIVE_ARGS: --resumable 'retrain/*', --budget-checkpoints, --rollouts, --tensorboard, --videos, --budget-mb
	$(PY) -m legged_design.stages.archive "$(RUN_DIR)" --to "$(TO)" $(ARCHIVE_ARGS)

restore: $(PY)  ## the archive FROM made the run directory RUN again, every file checked against its manifest; ARCHIVE_ARGS=--replace replaces a run of the same provenance
	$(PY) -m legged_design.stages.restore "$(FROM)" --run "$(RUN_DIR)" $(ARCHIVE_ARGS)

clean-runs:  ## delete all outputs under runs/
	rm -rf runs
