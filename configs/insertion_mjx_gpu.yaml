# Table 5.4 as batched MJX rollouts (GPU): the JAX insertion policy (bt.compile tick with the
# edge search + compliance controller) on the MJX bench, ONE rollout of 50 trials per category
# (the variants share one MJX structure: make_bench(visual=False)), the five compiled at once in
# threads; per-trial outcomes compared with the same policy on the C-MuJoCo host and with the
# host phases (insertion_table s3_edge40_seed0), both in benchmarks/insertion_mjx_seed0.
#   full:  scripts/gpu_run.sh python3 -m bttamp.cli run configs/insertion_mjx_gpu.yaml results_dir=$OUT
#   short: scripts/gpu_run.sh python3 -m bttamp.cli run configs/insertion_mjx_gpu.yaml run=gpu_bnc \
#            mjx_categories=[bnc] results_dir=$OUT
# (on the same warm machine the full run then finds the BNC compile in .jaxcache). A rollout
# ends when all its trials have ended or at t_max: 40 s covers every seed-0 host trial (slowest
# insert + unplug 32 s, a BNC) and bounds the time of a batch with a stuck trial.
# results: $OUT/insertion_mjx/<run>/ (mjx_trials.jsonl per trial, trials.csv, table_5_4.csv,
# metrics.json: mjx_compile_s/<cat>, mjx_rollout_s/<cat>, mjx_compile_wall_s, agreement/...)
# CPU check here (2 cores, load ~30): mjx_categories=[dsub,rj45] mjx_trials=2 t_max=1.5 ran end to
# end: two compiles in threads 1846 s wall (278 CPU s for the whole run), rollouts 10 / 22 s; the
# agreement with the 60 s host outcomes is 0/4 there by construction (all four still in Search
# at 1.5 s, the host ones done); results/insertion_mjx/s4_cpu_check.
experiment: insertion_mjx
run: gpu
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
host: false             # the host outcomes come from benchmarks/insertion_mjx_seed0
host_phases: false
phases_table: ""
mjx: true
mjx_trials: null
mjx_categories: []
mjx_chunk: 100
mjx_parallel_compile: true
t_max: 40.0             # s simulated (see above)
import_dirs: [benchmarks/insertion_mjx_seed0]
