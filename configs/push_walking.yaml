# Walking Cassie (PD on virtual constraints + ALIP footsteps) pushed laterally during its
# 3rd step: issue 7's first robustness look. Heavy to compile on CPU (minutes); on a GPU use
#   phases=[0.0,0.1,...,0.9] magnitudes=[0.1,0.2,0.3,0.4,0.5] seeds=16 chunk_size=4096
experiment: push_demo
run: walking
controller: pd_alip
speed: 0.0
directions_deg: [90, 270]
phases: [0.2, 0.6]
magnitudes: [0.3]
trigger_step: 3
seeds: 1
kind: velocity
duration: 3.0
record_every: 40
chunk_size: 8
sim:
  init_qpos_noise: 0.01  # rad: seeds differ in the initial pose
