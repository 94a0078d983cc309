# Thesis §5.6.1: the electromechanical assembly task, planned (PDDL, LPG) from the knowledge
# base and executed by the plan executor with one behavior tree per action on the C-MuJoCo
# arm world, with injected faults, ending with the module's output check.
experiment: assembly_task
run: default
connectors: [dsub, iec, bnc]   # one connector per category, storage -> module
trials: 1                      # thesis: 10 (each about a few CPU minutes here)
faults: [moved_rack, dropped_nut, failed_insertion, coupling_fault, stuck_plug]
position_error: 0.001          # m, port-pose estimate error radius
fault_insertion_error: 0.03    # m, the failed first insertion's estimate error
rack_shift: [0.012, -0.01, 0.0]
tick: 0.01                     # s per executor tick
max_replans: 3
plugging: arm                  # arm: the fingers carry the plug, contact and locks on the arm (every connector); bench: all on the bench
fault_repeats: 2               # coupling_fault / stuck_plug fail this many attempts (the trees retry twice: the executor replans)
perception: sim                # sim: poses from the sim state, sampled port error; fiducial: the module's ArUco marker on the wrist camera (MUJOCO_GL=egl)
