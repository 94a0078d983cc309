# Thesis §3.5: gait library of OWS motion primitives (crossed-leg and wide-step candidates from
# T_SE, eq. 3.5 with self-collision), every feasible one re-checked with C MuJoCo. This default
# is a CPU-sized handful; configs/gait_library_full.yaml is the thesis set (729 + 6).
experiment: gait_library
run: default
crossed_limit: 6
wide_limit: 2
n_intervals: 3
collision_substeps: 3
collision_substeps_end: 15
termination: first_feasible
max_iter: 150
stall_iter: 45
stall_viol: 0.1
warm_start: false
workers: 0
chunk_size: 4
crossed_width: -0.05   # m
mirror: true
verify: true
dense: 40
