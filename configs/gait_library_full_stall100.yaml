# Thesis §3.5 gait library, the thesis set (729 crossed + 6 wide) as configs/gait_library_full.yaml
# but with the stall stop at 100 iterations instead of 60: session 3 re-solved 6 of the full
# run's 55 stall-stopped candidates without the stall stop and 5 were feasible (34-79
# iterations; one BLAS thread per worker, which makes the iterates reproducible). A new
# fingerprint: solves from scratch (~26-30 min on 2 idle cores); resumable: rerun the same
# command. Exports the table from the MuJoCo re-check and writes track_inputs.npz for
# benchmarks/trajopt_track.py (GPU).
experiment: gait_library
run: full_stall100
crossed_limit: -1
wide_limit: -1
n_intervals: 3
collision_substeps: 3
collision_substeps_end: -1
termination: feasible
max_iter: 150
stall_iter: 100
stall_viol: 0.1
swing_apex: false   # solved before the apex swing-foot rows existed (session 3): keeps resuming
warm_start: false
workers: 0
chunk_size: 4
crossed_width: -0.05   # m
mirror: true
verify: true
dense: 40
progress: false
stance_hold: knots  # the session-4 stance-foot rows and IPOPT settings (session 5 defaults are
max_soc: 4          # midpoints and 0): keeps resuming
