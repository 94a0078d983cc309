# configs/push_walking_gpu.yaml with the step-timing adaptation (WalkingConfig.step_timing) and
# a random push side: PD + ALIP at 0, 0.5 and 1.0 m/s (one batch), pushed left or right (90 /
# 270 deg) by 0.1-0.5 m/s at 32 uniformly random phases of step 6 (right stance) or 7 (left
# stance), 4 initial-pose seeds: 3 x 2 x 2 x 32 x 5 x 4 = 7,680 robots in one vmap (the same
# count and ticks as push_walking_gpu.yaml, ~2 min plus the compile on one H100). Heat maps per
# speed: phase x magnitude and phase x direction, survival and recovery, Wilson intervals.
#   scripts/gpu_run.sh python3 -m bttamp.cli run configs/push_walking_timing_gpu.yaml results_dir=${OUT:-results}
# Without the adaptation (the same trials): add step_timing=false run=gpu_pd_timing_off.
experiment: push_demo
run: gpu_pd_timing
controller: walking
walking:
  law: pd
  footstep: alip
step_timing: true
speeds: [0.0, 0.5, 1.0]
speed_ramp_s: 1.0
directions_deg: [90, 270]
trigger_steps: [6, 7]
phase_sampling: uniform
n_phases: 32
phase_seed: 0
magnitudes: [0.1, 0.2, 0.3, 0.4, 0.5]
seeds: 4
kind: velocity
duration: 6.0
record_every: 40
chunk_size: 7680
recovery_window: 1.0
recovery_tolerance: 0.1
sim:
  init_qpos_noise: 0.01  # rad: seeds differ in the initial pose
