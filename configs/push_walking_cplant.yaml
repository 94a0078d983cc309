# Issue 7's "0.3 m/s lateral push at a random phase in 90 % of trials" on the C-MuJoCo plant
# (plant: c; the walking controller jitted and vmapped, C MuJoCo physics, ~20x cheaper than MJX
# here): PD + ALIP at 0.5 m/s, pushed 0.3 m/s left or right at a uniformly random phase of step
# 6 (right stance) or 7 (left stance), so the push side is random too: 2 directions x 2 steps x
# 16 phases = 64 trials, followed >= 3.4 s after the push. step_timing: the WalkingConfig
# step-timing adaptation (bttamp.control._footstep.alip_step_time).
# Measured (session 5, CPU here, 2 cores at load 7-9, C plant, 0.3 m/s, 64 trials):
#   step_timing: true  (run=wp_on_v05, 193 s CPU user+sys): 64 / 64 up (Wilson 95 % 94-100 %),
#     55 / 64 recovered (75-92 %); toward the stance foot 31 / 31 up, 24 / 31 recovered (the
#     misses end 0.10-0.14 m/s off, drifting back against the push: the lateral speed integral).
#   step_timing=false  (run=wp_off_v05, 238 s CPU): 41 / 64 up (52-75 %), 37 / 64 recovered;
#     toward the stance foot 12 / 31 up (39 %), toward the swing foot 29 / 33.
#   'speeds=[0.0,1.0]' n_phases=8 chunk_size=64 (run=wp_on_v00_v10, 226 s CPU; 32 per speed):
#     0 m/s 32 / 32 up (89-100 %), 25 / 32 recovered; 1.0 m/s 31 / 32 up (84-99 %), 13 / 32
#     recovered (the misses walk 1.09-1.14 m/s over the last 1 s); the one fall: toward the
#     stance foot at controller phase 0.23 of step 7, 0.8 s after the push. At 1.0 m/s the
#     adaptation also fired before the push (start-up) in 30 / 32 trials, at 0 m/s in 2 / 32.
#   walking.law=passivity n_phases=8 (run=wp_pas_on_v05b, 209 s CPU; T 0.275 s): 32 / 32 up and
#     recovered (89-100 %), 16 / 16 toward the stance foot; never fired before the push.
#   speed_integral_lateral_gain=0.0 n_phases=8 (run=wp_on_v05_latint0, 123 s CPU; PD, 0.5 m/s):
#     32 / 32 up and recovered (89-100 %; 17 / 17 toward the stance foot): without the lateral
#     speed integral nothing winds up during the push (unpushed walking with it not measured).
#   Session 6: speed_integral_lateral_gain is 0 by default for PD (WalkingConfig; unpushed, the
#     lateral integral made the PD gait weave from noisy starts), so the PD rows above measured
#     with the integral on are now walking.speed_integral_lateral_gain=0.5; passivity keeps it.
#     (step_timing, speed_integral_lateral_gain at the top level: old spellings of walking.*.)
#   Session 6 defaults in MJX (run=s6_mjx_timing plant=mjx chunk_size=64 seeds=2, CPU here, 9.5 min):
#     128 / 128 survived, 128 / 128 recovered (Wilson 95% 97-100%), survivors' speed error <= 0.060 m/s.
experiment: push_demo
run: walking_cplant
plant: c
controller: walking
walking:
  law: pd
  footstep: alip
step_timing: true
speed: 0.5
speed_ramp_s: 1.0
directions_deg: [90, 270]
trigger_steps: [6, 7]
phase_sampling: uniform
n_phases: 16
phase_seed: 0
magnitudes: [0.3]
seeds: 1
kind: velocity
duration: 6.0
record_every: 40
chunk_size: 32
recovery_window: 1.0
recovery_tolerance: 0.1
sim:
  init_qpos_noise: 0.01  # rad: seeds differ in the initial pose
