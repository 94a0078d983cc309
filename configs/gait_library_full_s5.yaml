# The session-5 full gait library (results/gait_library/full_s5: 735 solved, 597/729 crossed
# and 5/6 wide solver-feasible, 592 passed the MuJoCo re-check, the 10 failures self-collision
# dips between the checked points; 1,266 CPU s) with its settings pinned, so the folder keeps
# resuming / re-exporting after session 6 changed the defaults (collision_substeps_end 7,
# termination first_feasible; configs/gait_library_full.yaml).
experiment: gait_library
run: full_s5
crossed_limit: -1
wide_limit: -1
n_intervals: 3
collision_substeps: 3
collision_substeps_end: -1
termination: feasible
max_iter: 150
stall_iter: 45
stall_viol: 0.1
swing_apex: true
stance_hold: midpoints
max_soc: 0
mumps_pivot_order: 7
warm_start: false
workers: 0
chunk_size: 4
crossed_width: -0.05   # m
mirror: true
verify: true
dense: 40
progress: false
