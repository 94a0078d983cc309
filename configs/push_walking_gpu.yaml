# The big version of configs/push_walking.yaml for one GPU (issue 7 push heat maps): PD + ALIP at
# 0, 0.5 and 1.0 m/s (one batch: speed is a sweep axis), pushed left or right (90 / 270 deg) by
# 0.1-0.5 m/s at 64 uniformly random phases of the 6th step, 4 initial-pose seeds:
# 3 x 2 x 64 x 5 x 4 = 7,680 robots in one vmap, 12,000 ticks each (92 M robot-ticks; H100 PD loop
# ~0.8 us per robot-tick at 16k, so ~2 min plus the compile). Writes survival / recovery heat maps
# per speed (phase x magnitude, phase x direction) and metrics with Wilson intervals.
#   scripts/gpu_run.sh python3 -m bttamp.cli run configs/push_walking_gpu.yaml results_dir=${OUT:-results}
# Passivity + ALIP at 0.5 m/s, same protocol (2,560 robots):
#   scripts/gpu_run.sh python3 -m bttamp.cli run configs/push_walking_gpu.yaml results_dir=${OUT:-results} \
#     run=gpu_passivity_v05 walking.law=passivity 'speeds=[0.5]' chunk_size=2560
experiment: push_demo
run: gpu_pd
controller: walking
walking:
  law: pd
  footstep: alip
speeds: [0.0, 0.5, 1.0]
speed_ramp_s: 1.0
directions_deg: [90, 270]
phase_sampling: uniform
n_phases: 64
phase_seed: 0
magnitudes: [0.1, 0.2, 0.3, 0.4, 0.5]
trigger_step: 6
seeds: 4
kind: velocity
duration: 6.0
record_every: 40
chunk_size: 7680
recovery_window: 1.0
recovery_tolerance: 0.1
sim:
  init_qpos_noise: 0.01  # rad: seeds differ in the initial pose
