# Steady walking at 0.4/0.5/0.6 m/s (thesis Fig. 3.7), PD on virtual constraints + ALIP.
# Longer / bigger on a GPU, e.g. duration_s=60 speeds=[0.0,0.25,0.5,0.75,1.0,1.25,1.5]
experiment: walk_steady
run: default
speeds: [0.4, 0.5, 0.6]
duration_s: 10.0
law: pd
footstep: alip
