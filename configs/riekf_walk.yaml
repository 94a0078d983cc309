# Thesis Fig. 4.2-4.4: RIEKF vs IMU dead reckoning, kinematic velocity (raw, low-passed), QEKF.
# Until the walking controller (issue 7) exists the log comes from motion=held_stepping (Cassie
# carried at `speed` while its legs step, C MuJoCo). With walking: motion: walking.
experiment: riekf_walk
run: default
motion: held_stepping
duration: 47.0          # s (thesis)
speed: 0.45             # m/s (thesis)
step_time: 0.4          # s
contact_force: 30.0     # N
contact_timeconst: 0.002
contact_point: heel
imu:                    # VN-100 figures (bttamp.estimation.Vn100)
  rate_hz: 800.0
  encoder_std: 0.0002
filter:
  contact_noise: 0.05
  imu_scale: 3.0
  encoder_std: 0.001
  init_tilt_error_deg: 30.0
  lowpass_tau: 0.1
  qekf: true
