# Foundation demo: zero-torque Cassie pushed in 4 directions x 2 magnitudes (8 robots, CPU).
# Scale up on a GPU with e.g. directions_deg=[0,30,...] magnitudes=[...] chunk_size=4096.
experiment: push_demo
run: default
directions_deg: [0, 90, 180, 270]
magnitudes: [0.3, 0.6]
kind: velocity
push_time: 0.05
duration: 0.5
chunk_size: 8
sim:
  iterations: 4
  ls_iterations: 8
  collision: feet_pelvis
