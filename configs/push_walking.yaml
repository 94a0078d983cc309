# Walking Cassie (PD on virtual constraints + ALIP footsteps, the WalkingConfig defaults) at
# 0.5 m/s, pushed 0.3 m/s left or right at a uniformly random phase of its 6th step (16 phases x
# 2 initial-pose seeds per direction: 64 trials), followed >= 3 s after the push: issue 7's
# "0.3 m/s lateral push at a random phase in 90 % of trials". CPU: ~1 min compile, then one vmap
# of 64. Other speeds / laws: 'speeds=[0.0,1.0]' chunk_size=128 (one batch), or
# walking.law=passivity (use another run=). The big version for one GPU (0 / 0.5 / 1.0 m/s x
# magnitudes 0.1-0.5 x 64 phases x 4 seeds): configs/push_walking_gpu.yaml.
experiment: push_demo
run: walking
controller: walking
walking:
  law: pd
  footstep: alip
speed: 0.5
speed_ramp_s: 1.0
directions_deg: [90, 270]
phase_sampling: uniform
n_phases: 16
phase_seed: 0
magnitudes: [0.3]
trigger_step: 6
seeds: 2
kind: velocity
duration: 6.0
record_every: 40
chunk_size: 64
recovery_window: 1.0
recovery_tolerance: 0.1
sim:
  init_qpos_noise: 0.01  # rad: seeds differ in the initial pose
