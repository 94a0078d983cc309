# The session-4 full gait library (results/gait_library/full_s4: 735 solved, 663/729 crossed
# feasible, 562/668 passed the MuJoCo re-check, 103 of the failures stance-foot drift between
# knots) with its settings pinned, so the folder keeps resuming / re-exporting after session 5
# changed the defaults (stance_hold midpoints, max_soc 0, stall_iter 45;
# configs/gait_library_full.yaml).
experiment: gait_library
run: full_s4
crossed_limit: -1
wide_limit: -1
n_intervals: 3
collision_substeps: 3
collision_substeps_end: -1
termination: feasible
max_iter: 150
stall_iter: 60
stall_viol: 0.1
swing_apex: true
stance_hold: knots
max_soc: 4
warm_start: false
workers: 0
chunk_size: 4
crossed_width: -0.05   # m
mirror: true
verify: true
dense: 40
progress: false
