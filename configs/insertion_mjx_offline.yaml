# Table 5.4 and the MJX/host agreement recomputed offline (nothing is simulated): the MJX
# outcomes of a finished or cut run folder (its mjx_trials.jsonl, e.g. a GPU run the lead
# dropped under results/gpu/insertion_mjx/<run>/) against the host outcomes of
# benchmarks/insertion_mjx_seed0 (the JAX policy on C MuJoCo and the host phases, seed 0).
#   .venv/bin/bttamp run configs/insertion_mjx_offline.yaml run=gpu_offline \
#       'import_dirs=[results/gpu/insertion_mjx/gpu,benchmarks/insertion_mjx_seed0]'
# A folder with a config.yaml must have drawn the same trials (seed, categories, trials,
# variants, errors) with the same policy settings, else the run stops naming the key; a
# trial a cut rollout never ended is in no MJX count (table_5_4.csv: mjx_n per category);
# metrics.json: imported/<folder>/<rollout>/{ended,t_sim,total_s,chunks} from each folder's
# mjx_progress.jsonl. When two folders hold the same plant's trial, the later folder's wins.
# Writes results/insertion_mjx/<run>/{trials,table_5_4,agreement}.csv and metrics.json.
experiment: insertion_mjx
run: offline
categories: [dsub, iec, bnc, rj45, hdmi]
trials: 50
variants: [0, 2, 4, 6, 8]
position_error: 0.5
angle_error_deg: 1.0
strategy: edge
search_pitch: 0.0006
search_speed: 0.03
timeout: 120.0
phase_params: {}
host: false
host_phases: false
phases_table: ""
mjx: false
cached_only: true
import_dirs: [results/gpu/insertion_mjx/gpu, benchmarks/insertion_mjx_seed0]
