# Speed sweep PD vs passivity, both with ALIP footsteps (thesis Fig. 4.5 left). CPU-sized;
# each law takes its own defaults (WalkingConfig.for_law: passivity T 0.3 s, max_step 0.8 m;
# walking.passivity_* keys override the passivity law only);
# both laws run in one batched rollout (one compile). The issue-7 sweep on one GPU (batch 72):
#   scripts/gpu_run.sh python3 -m bttamp.cli run configs/walk_sweep.yaml run=gpu_60s \
#     results_dir=${OUT:-results} 'speeds=[0.0,0.25,0.5,0.75,1.0,1.25,1.5,1.75,2.0]' \
#     duration_s=60 seeds=4 record_every=100 chunk_s=10
# (chunk_s: per_robot_partial.csv after each 10 s, so a cut run keeps its table). Session 6 on
# this CPU (MJX, 2 seeds x 0/0.5/1.0/1.5/2.0 m/s x both laws, 20 s): run=s6_cpu_20s
# 'speeds=[0.0,0.5,1.0,1.5,2.0]' seeds=2 duration_s=20 chunk_s=10 (walk_sweep docstring).
experiment: walk_sweep
run: default
laws: [pd, passivity]
speeds: [1.0, 1.5, 2.0]
duration_s: 5.0
