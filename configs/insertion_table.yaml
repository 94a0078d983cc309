# Thesis Table 5.4: connector insertion/removal success and cumulative phase times, plus a
# robustness heat map (position error x angle error). Host run, C MuJoCo bench.
# Success rates carry Wilson 95 % intervals (table_5_4.csv: ci95_lo, ci95_hi).
experiment: insertion_table
run: default
categories: [dsub, iec, bnc, rj45, hdmi]
run_categories: []      # run only these ([]: all); the sampler draws every category: same trials
trials: 50              # per category (thesis: 50)
variants: [0, 2, 4, 6, 8]
position_error: 0.5     # x connector diagonal (thesis: 50 %)
angle_error_deg: 1.0    # per axis, uniform +-
strategy: edge          # spiral | lissajous | tilt | edge (BNC: spiral)
search_pitch: 0.0006    # m per turn
search_speed: 0.03      # m/s
timeout: 120.0          # s simulated per skill (Insert, then Unplug)
phase_params: {}        # PhaseParams overrides by name (defaults: insertion_contact.PhaseParams;
                        # session 3: edge_speed 0.04, edge_move_speed 0.1, speed_limit 0.1 m/s,
                        # yaw sweep and Embed wiggle on)
heatmap_position: [0.1, 0.3, 0.5, 0.7]
heatmap_angle_deg: [0.0, 1.5, 3.0]
heatmap_trials: 1
heatmap_categories: [dsub, bnc]
meet: linear            # linear (eq. 5.11) | pbvs (insertion_pbvs: PBVS on the marker-estimated hole)
pbvs_sensor: noisy      # noisy (measurement model) | camera (rendered, needs MUJOCO_GL=egl)
