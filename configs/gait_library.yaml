# Thesis §3.5: gait library of OWS motion primitives (crossed-leg and wide-step candidates from
# T_SE, eq. 3.5 with self-collision). The thesis set is crossed_limit: -1 (729) and
# wide_limit: -1; this default is a CPU-sized handful. Feasible counts are reported beside the
# thesis' 520/729.
experiment: gait_library
run: default
crossed_limit: 2
wide_limit: 1
n_intervals: 4
collision_substeps: 3
workers: 0
chunk_size: 4
crossed_width: -0.05   # m
mirror: true
