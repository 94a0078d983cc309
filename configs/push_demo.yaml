# Foundation demo: zero-torque Cassie pushed in 4 directions x 2 phases x 2 magnitudes
# (16 robots, CPU). Scale up on a GPU, e.g.
#   directions_deg=[0,45,90,135,180,225,270,315] phases=[0.0,0.2,0.4,0.6,0.8] seeds=8 chunk_size=4096
experiment: push_demo
run: default
directions_deg: [0, 90, 180, 270]
phases: [0.1, 0.5]
magnitudes: [0.3, 0.6]
seeds: 1
kind: velocity
duration: 0.5
chunk_size: 8
sim:
  iterations: 4
  ls_iterations: 8
  collision: feet_pelvis
