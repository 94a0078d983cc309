# Walking Cassie (PD on virtual constraints + ALIP footsteps, the WalkingConfig defaults) at
# 0.5 m/s, pushed 0.3 m/s left or right at a uniformly random phase of its 6th step (16 phases x
# 2 initial-pose seeds per direction: 64 trials), followed >= 3 s after the push: issue 7's
# "0.3 m/s lateral push at a random phase in 90 % of trials". CPU: ~1 min compile, then one vmap
# of 64. Other speeds / laws: 'speeds=[0.0,1.0]' chunk_size=128 (one batch), or
# walking.law=passivity (use another run=). The big version for one GPU (0 / 0.5 / 1.0 m/s x
# magnitudes 0.1-0.5 x 64 phases x 4 seeds): configs/push_walking_gpu.yaml.
# Measured (session 4, CPU here, 2 cores at load 20-30; run=s4_pd_v05, 260 s CPU user+sys):
# 29 / 64 survive (45 %, Wilson 95 % 34-57 %), 27 / 64 also back within 0.1 m/s of the command.
# Step 6 is always a right-stance step, so 90 deg pushes toward the swing foot and 270 deg toward
# the stance foot: 90 deg 24 / 32 (every fall pushed after the footstep freeze, controller phase
# >= 0.865, or early in the next step); 270 deg 5 / 32 (up only when pushed at controller phase
# >= 0.77); falls come 0.9-1.3 s (2-3 steps) after the push. Same trials with step_width 0.26:
# 37 / 64 (270 deg 13 / 32); with speed_integral_gain 0 (270 deg only, 16): 10 / 16.
# 'speeds=[0.0,1.0]' (run=s4_pd_v00_v10, 128 trials, 432 s CPU): 0 m/s 27 / 64 (42 %, 31-54 %),
# 1.0 m/s 24 / 64 (38 %, 27-50 %); toward the stance foot 3 / 32 and 0 / 32.
# walking.law=passivity n_phases=8 seeds=1 (run=s4_pas_v05_16, control at 3969370: T 0.3 s,
# max_step 0.8 m, hip-yaw D term; 165 s CPU): 16 / 16 up and recovered (Wilson 81-100 %), 8 / 8
# toward the stance foot.
# PD + ALIP with walking.step_period=0.3 (T 0.275 s at 0.5 m/s instead of 0.395 s; same 16 phases
# per direction, runs s4_pd_v05_T03_r / _l, 170 s CPU): 32 / 32 up and recovered (Wilson 89-100 %):
# the step time, i.e. how soon the push-side foot swings, decides the stance-side pushes.
# Session 5: the step-timing adaptation (push_demo key step_timing, WalkingConfig.step_timing)
# and a random push side (trigger_steps [6, 7]); C-plant version and numbers:
# configs/push_walking_cplant.yaml; GPU: configs/push_walking_timing_gpu.yaml.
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
