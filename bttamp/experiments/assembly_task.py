"""The §5.6.1 electromechanical assembly task, planned and executed on the physical world.

Per trial: the knowledge cell of the scene (``knowledge.assembly_scene_xml`` with two nuts and
one connector per entry of ``connectors``) gives the PDDL problem; LPG plans it (plan time is
the engine's wall time); the executor runs every action's behavior tree
(``manipulation/assembly_trees.xml``) with the real skills on a C-MuJoCo ``ArmWorld``:
unfasten both nuts at site A with the nut driver, take the gripper, carry the module by its
handle to site B, fasten both nuts there, unplug each connector from storage and insert it into
its module port, put the tools back. The plan time is the engine's wall time
(``plan_time_s``; it grows with the machine's load) and its CPU time (``plan_cpu_s``).
Connector contact runs on the arm (``plugging: arm``) or the insertion bench (``bench``);
everything else is the arm scene's physics. At the end the
module's output check (``module_output``) is measured on the simulation.

Injected faults (``faults``), each once per trial:

* ``moved_rack``: the rack and its tools are moved by ``rack_shift`` after the survey; the
  first tool attach fails and the attach tree re-locates the rack from its fiducial;
* ``dropped_nut``: the socket's magnet lets go of the first nut it picks up from the nut tray,
  5 mm up (it falls back onto the tray); the nut driver reports the lost nut, and the fasten
  tree's retry fetches it again;
* ``failed_insertion``: the first port-pose estimate of the first module port is off by
  ``fault_insertion_error``; the insertion fails and the insert tree re-perceives and retries;
* ``coupling_fault``: the quick changer does not lock the gripper ``fault_repeats`` (2) times;
  both attempts of the attach tree fail, the executor halts, records why and replans from the
  current knowledge base (the attach is undone), and the new plan's attach succeeds;
* ``stuck_plug``: the second storage plug is seized for ``fault_repeats`` unplug attempts; the
  unplug tree's two attempts fail and the executor replans the same way.

``plugging: arm`` (the default): the gripper unplugs every connector from storage (BNC's twist
and RJ45's tab locks included, since session 5), carries and inserts and locks it with the
insertion phases on the arm (``manipulation._arm_insertion``). ``plugging: bench``: every
connector on the insertion bench.

Counters per trial: behaviors (action trees started), actions (skill leaves started) and
replans, as the thesis reports them (34 / 148 / 2 for its run).

Measured (CPU here, 2 cores at load average 10-16; ``trials=5`` at ``seed=0`` and ``seed=5``,
all three faults in every trial): 10 of 10 trials reached the goal with a valid module output,
every fault recovered by its behavior tree (0 replans); 22 behaviors and 49-50 actions per run
(22-action plans); LPG wall time 0.14-0.88 s under that load (6 of 10 under the thesis' 0.52 s;
engine CPU time 0.07-0.36 s over 10 separate plans of this problem); 345-368 s simulated and
114-126 s CPU per trial. The bench also failed once on its own (a D-Sub set-up search at 1 mm
error, seed 0), recovered by the unplug tree's retry.

Sessions 3-4, ``plugging: arm`` with all five faults. Session 3 (load 20-33): 7 of 10; the three
failures were the D-Sub on the arm never going in after the injected failed first insertion.
The cause (session 4, reproduced with a single unplug + insert on the arm, 25 s CPU): not the
failed attempt - a fresh insertion failed the same way at estimate errors (-0.8, 0) and
(-0.1, 0.79) mm. The plug reached the bottom, but the bottom-out probe, which measures the tip
through the TCP, read the pads' compliance (1.2-1.3 mm against 1.2 mm; the true tip moved
0.4 mm) as "beside the port"; the false miss sent the search away from the port, and the jams
that followed slid the plug 5 mm up the pads, after which no attempt could seat it. Fixed on
the arm by a 0.5 s / 2 mm probe (``_arm_insertion.ARM_PHASE``) and, for a plug that slid in
the fingers, a re-grasp in the insert tree's recovery branch (``ReseatConnector``: back into
its storage port, grasped again; it measured the slip and found no re-grasp needed in the
runs below: their simulated time did not grow by a re-grasp's ~30 s).

Session 4 (commit 1669553; ``run=s4_a seed=0 trials=3``, ``s4_b seed=3 trials=2``, ``s4_c seed=5
trials=3``, ``s4_d seed=8 trials=2``, four processes at nice 10; CPU here, 2 cores at load
average 19-37): **10 of 10** trials with a valid module output, every fault recovered:
moved_rack and dropped_nut and failed_insertion by their trees, coupling_fault and stuck_plug
by one replan each (24 behaviors / 58 actions / 2 replans in every trial, 22-action plans; 7
skill failures per trial, all injected or their consequence). Plan time, first plan: LPG wall
0.49-1.11 s (mean 0.72; the load), engine CPU 0.069-0.097 s (thesis 0.52 s). 401.7-404.0 s
simulated and 123-181 s CPU per trial (mean 160 s; thesis 10 min 14 s wall). Repeats of seeds 2
and 7 in separate processes (``s4_e``, ``s4_f``) also passed. D-Sub and IEC unplugged and
inserted on the arm (4 arm contacts per trial), BNC on the bench.

Session 5: every connector on the arm (BNC's twist lock and RJ45's tab too; the bench bridge
is used only with ``plugging: bench``). ``run=s5_a seed=0 trials=1`` (stopped after its first
trial to restart with per-trial saving) and ``run=s5_b seed=1 trials=9``, one process at nice
10 (CPU here, 2 cores at load average 6-11): **10 of 10** trials
(seeds 0-9) with a valid module output, all five faults recovered in every trial as in
session 4 (moved_rack, dropped_nut, failed_insertion by their trees; coupling_fault and
stuck_plug by one replan each): 24 behaviors / 58 actions / 2 replans per trial, 22-action
plans, 7 skill failures per trial (all injected or their consequence), 6 arm contacts (each
connector unplugged and inserted on the arm, BNC twist-locked and pull-tested on it; no
re-grasp was needed). First plan: LPG wall 0.14-0.27 s (mean 0.21), engine CPU
0.067-0.093 s (seeds 1-9; thesis 0.52 s). 414.9-416.9 s simulated, 124-158 CPU s per trial
(mean 136; the s5_b process 1232 CPU s for 9 trials in 50 min wall). Found on the way: the
fingers opened fully at the BNC port after its twist (fingers along the port row) reached
the seated IEC plug 50 mm away and unseated it; plugs are now released with a partial
opening (``_arm_insertion.release_gap``).

``perception: fiducial`` (``MUJOCO_GL=egl``): DetectObject measures the module from its ArUco
marker and the ports from it (``_assembly.locate_module``), instead of the sim state and the
sampled error. Untested in the whole task: a seed-0 trial with it (commit 8743e83, load 17-37)
had used 21.8 CPU min without finishing (a sim-state trial: 2-3) and was stopped; the cause
was not found. Session 5 (CPU here): the connector half of the task with it - the module on
site B, DetectObject of the module, then for D-Sub, IEC and BNC unplug, DetectObject of the
port and the insert tree's Fallback (Reseat, re-detect, insert), with the failed_insertion
fault on the first port - finished in 142.5 s simulated and 37.9 CPU s (port estimate errors
0.22-0.29 mm), so the time goes elsewhere; not re-run whole (the 10 trials above had the CPU).
``cpu_limit_s`` and ``profile`` stop such a trial and write where its CPU time went.
"""

from __future__ import annotations

import dataclasses
import os
import resource
import time
from typing import Literal

import numpy as np

from bttamp.config import ExperimentConfig
from bttamp.results import RunDir

FAULTS = ("moved_rack", "dropped_nut", "failed_insertion", "coupling_fault", "stuck_plug")
THESIS = {"plan_time_s": 0.52, "behaviors": 34, "actions": 148, "replans": 2}


class Config(ExperimentConfig):
    experiment: Literal["assembly_task"] = "assembly_task"
    connectors: list[str] = ["dsub", "iec", "bnc"]  # one connector per entry (categories)
    trials: int = 1  # thesis: 10
    faults: list[str] = list(FAULTS)  # injected in every trial
    position_error: float = 0.001  # m, radius of the port-pose estimate error
    fault_insertion_error: float = 0.03  # m, the faulty first estimate (failed_insertion)
    rack_shift: list[float] = [0.012, -0.01, 0.0]  # m (moved_rack)
    tick: float = 0.01  # s of simulated time per executor tick
    max_replans: int = 3
    engine: str = "lpg"
    planning_timeout: float = 30.0  # s
    plugging: Literal["bench", "arm"] = "arm"  # contact on the arm (every lock), else bench
    fault_repeats: int = 2  # failures of coupling_fault / stuck_plug (the trees retry twice)
    perception: Literal["sim", "fiducial"] = "sim"  # module/port poses: sim state + sampled
    # error, or the module's ArUco marker on the wrist camera (needs MUJOCO_GL=egl)
    cpu_limit_s: float = 0.0  # CPU s after which a trial is stopped (a failure); 0: none
    profile: bool = False  # cProfile each trial: profile_<seed>.txt (top functions, CPU)


def _check(cfg: Config) -> None:
    from bttamp.sim import arm_connectors as ac

    bad = [f for f in cfg.faults if f not in FAULTS]
    if bad:
        raise ValueError(f"assembly_task: faults {bad} unknown; known {list(FAULTS)}")
    if cfg.perception == "fiducial" and os.environ.get("MUJOCO_GL") not in ("egl", "osmesa"):
        raise ValueError("assembly_task: perception 'fiducial' renders the wrist camera: set "
                         "MUJOCO_GL=egl (or osmesa)")  # fmt: skip
    cats = [c for c in cfg.connectors if c not in ac.CATEGORIES]
    if cats or len(set(cfg.connectors)) != len(cfg.connectors):
        raise ValueError(f"assembly_task: connectors must be distinct of {ac.CATEGORIES}, "
                         f"got {cfg.connectors}")  # fmt: skip


def _drop_nut_hook():
    """World hook: the first nut the socket's magnet picks up from the nut tray slips off it
    once lifted 5 mm (it falls back onto the tray)."""
    from bttamp.sim import arm_constants as K
    from bttamp.sim import arm_mechanisms as mech

    state = {"done": False, "held": None, "pick_z": None}

    def hook(world):
        if state["done"]:
            return
        held = mech.socket_engaged(world.scene, world.data)
        held = held if held is not None and held.startswith("nut") else None
        prev, state["held"] = state["held"], held
        tcp = world.data.site_xpos[world.model.site(K.DRIVER_TCP).id]
        tray = world.data.site_xpos[world.model.site(K.NUT_TRAY).id]
        if held is not None and prev is None and np.linalg.norm((tcp - tray)[:2]) < 0.04:
            state["pick_z"] = float(tcp[2])  # the magnet just took a nut off the tray
        if held is None:
            state["pick_z"] = None
        elif state["pick_z"] is not None and tcp[2] > state["pick_z"] + 0.005:
            mech.set_socket(world.scene, world.data, False)
            world.note("fault", f"{held} dropped while lifted off the tray")
            state["done"] = True

    return hook


def run_trial(cfg: Config, seed: int) -> dict:
    """One planned and executed assembly; returns its metrics row (and the failure log)."""
    from bttamp.manipulation import SKILLS, ArmKinematics, ArmWorld, skill_registry
    from bttamp.manipulation import knowledge as kb
    from bttamp.manipulation import planning as pl
    from bttamp.manipulation._arm_insertion import set_connector_friction
    from bttamp.manipulation._assembly import (
        AssemblyBinding,
        BenchBridge,
        _body_T,
        inject_fault,
        module_output,
        move_rack,
    )
    from bttamp.sim import arm_constants as K
    from bttamp.sim.arm import ArmSceneConfig, make_arm_scene

    cpu0 = time.process_time()
    n = len(cfg.connectors)
    scene = make_arm_scene(ArmSceneConfig())
    world = ArmWorld(scene, _KIN.get() or _KIN.set(ArmKinematics()))
    world.advance(0.2)
    binding = AssemblyBinding.default(cfg.connectors)
    world.binding = binding
    rng = np.random.default_rng(seed)
    world.bench = BenchBridge(scene.cfg.geometries(), cfg.position_error, rng)
    world.frames.add_frame(binding.rack, _body_T(world, K.RACK))  # the survey
    if "moved_rack" in cfg.faults:
        move_rack(world, cfg.rack_shift)
    if "dropped_nut" in cfg.faults:
        world.hooks.append(_drop_nut_hook())
    if "failed_insertion" in cfg.faults and n:
        world.bench.faults["module_port0"] = cfg.fault_insertion_error
    if "coupling_fault" in cfg.faults:
        inject_fault(world, "lock", K.GRIPPER, cfg.fault_repeats)
    if "stuck_plug" in cfg.faults and n:
        inject_fault(world, "stuck", f"storage_port{min(1, n - 1)}", cfg.fault_repeats)
    world.plugging = cfg.plugging
    world.perception = cfg.perception
    if cfg.plugging == "arm":
        set_connector_friction(world)

    cell = kb.load_knowledge(kb.PREDICATES_PATH, kb.assembly_scene_xml(n, 2, cfg.connectors))
    store = kb.LogicalStore.from_cell(cell)
    domain = pl.load_domain(predicates=cell.predicates)
    t0 = world.time
    plan_cpu = []  # CPU s of each engine call (the engine is a child process)
    plans = []

    def planner(d, s, g):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        plan = pl.plan_from_store(d, s, g, cfg.engine, cfg.planning_timeout)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        plan_cpu.append(r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime)
        plans.append(plan)
        return plan

    ex = pl.Executor(
        domain, store, cell.goal, SKILLS, context=world, planner=planner,
        config=pl.ExecutorConfig(max_replans=cfg.max_replans, dt=cfg.tick),
        trees=_TREES, registry=skill_registry(), advance=lambda t: world.advance(t0 + t),
    )  # fmt: skip
    if cfg.cpu_limit_s > 0:
        world.hooks.append(_cpu_limit_hook(cpu0, cfg.cpu_limit_s))
    prof = None
    if cfg.profile:
        import cProfile

        prof = cProfile.Profile(time.process_time)
        prof.enable()
    try:
        result = ex.run()
    except CpuLimit as e:  # the executor's state at the stop: a failed trial
        result = pl.ExecutionResult(False, ex.time, dataclasses.replace(ex.counters), (), (),
                                    tuple(plans), str(e))  # fmt: skip
    finally:
        if prof is not None:
            prof.disable()
    plugged = {f"conn{i}": f"module_port{i}" for i in range(n)}
    output = module_output(world, binding, plugged)
    skill_failures = [(t, who, what) for t, who, what in world.log if what.startswith("FAILURE")]
    c = result.counters
    return {
        "seed": seed,
        "success": bool(result.success),
        "valid_output": bool(output["valid"]),
        "behaviors": c.behaviors,
        "actions": c.actions,
        "replans": c.replans,
        "plan_time_s": result.plans[0].planning_time if result.plans else float("nan"),
        "plan_cpu_s": plan_cpu[0] if plan_cpu else float("nan"),
        "planning_time_total_s": float(sum(p.planning_time for p in result.plans)),
        "plan_actions": len(result.plans[0].items) if result.plans else 0,
        "sim_time_s": world.time - t0,
        "cpu_s": time.process_time() - cpu0,
        "skill_failures": len(skill_failures),
        "executor_failures": len(result.failures),
        "message": result.message,
        "output": output,
        "log": [f"{t:8.2f} {who}: {what}" for t, who, what in skill_failures]
        + [f"{f.time:8.2f} executor: {f.reason}" for f in result.failures]
        + [f"{t:8.2f} {who}: {what}" for t, who, what in world.log if who == "fault"],
        "plan": result.plans[0].popf() if result.plans else "",
        "arm_contacts": sum(1 for r in world.bench.runs if r[0].endswith("-arm") and r[2]),
        "failures": [f"{f.time:8.2f} {f.reason}" for f in result.failures],
        "profile": _profile_text(prof) if prof is not None else "",
    }


class CpuLimit(RuntimeError):
    """A trial ran past ``Config.cpu_limit_s``."""


def _cpu_limit_hook(cpu0: float, limit: float):
    """World hook: raises ``CpuLimit`` (with the simulated time) once the process has used
    ``limit`` CPU s since ``cpu0``."""

    def hook(world):
        if time.process_time() - cpu0 > limit:
            raise CpuLimit(f"stopped at the CPU limit ({limit:.0f} s) at t={world.time:.2f} s")

    return hook


def _profile_text(prof, n: int = 40) -> str:
    import io
    import pstats

    buf = io.StringIO()
    st = pstats.Stats(prof, stream=buf)
    st.sort_stats("cumulative").print_stats(n)
    st.sort_stats("tottime").print_stats(n)
    return buf.getvalue()


class _Shared:
    """One host kinematics per process (it takes about a second to build)."""

    value = None

    def get(self):
        return self.value

    def set(self, v):
        self.value = v
        return v


_KIN = _Shared()


def _trees():
    import pathlib

    import bttamp.manipulation as manip

    return pathlib.Path(manip.__file__).with_name("assembly_trees.xml")


_TREES = _trees()


def _save(rows: list, out: RunDir) -> None:
    """Writes the trials so far (a long run that is stopped keeps its finished trials)."""
    cols = ("seed", "success", "valid_output", "behaviors", "actions", "replans", "plan_time_s",
            "plan_cpu_s", "planning_time_total_s", "plan_actions", "sim_time_s", "cpu_s", "skill_failures",
            "executor_failures", "arm_contacts")  # fmt: skip
    out.save_table("trials", {k: np.array([r[k] for r in rows]) for k in cols})
    (out.path / "failures.txt").write_text(
        "\n".join(
            f"trial {i} (seed {r['seed']}): {r['message']}\n" + "\n".join(r["log"])
            for i, r in enumerate(rows)
        )
        + "\n"  # fmt: skip
    )
    (out.path / "plan.txt").write_text(rows[0]["plan"] + "\n" if rows else "")
    for r in rows:
        if r["profile"]:
            (out.path / f"profile_{r['seed']}.txt").write_text(r["profile"])


def run(cfg: Config, out: RunDir) -> dict:
    _check(cfg)
    rows = []
    for i in range(cfg.trials):
        row = run_trial(cfg, cfg.seed + i)
        rows.append(row)
        ok = "ok" if row["success"] and row["valid_output"] else "FAILED"
        print(f"trial {i}: {ok}  behaviors {row['behaviors']} actions {row['actions']} "
              f"replans {row['replans']} plan {row['plan_time_s']:.3f} s (engine CPU "
              f"{row['plan_cpu_s']:.3f} s) sim {row['sim_time_s']:.1f} s cpu "
              f"{row['cpu_s']:.1f} s  {row['message']}", flush=True)  # fmt: skip
        for line in row["failures"]:
            print("    replan after:", line)
        for line in row["log"]:
            print("   ", line, flush=True)
        _save(rows, out)
    ok = [r["success"] and r["valid_output"] for r in rows]
    return {
        "trials": len(rows),
        "succeeded": int(sum(ok)),
        "success_rate": float(np.mean(ok)) if rows else float("nan"),
        "plan_time_s_max": float(max(r["plan_time_s"] for r in rows)) if rows else float("nan"),
        "plan_time_s_mean": float(np.mean([r["plan_time_s"] for r in rows])) if rows else 0.0,
        "plan_cpu_s_max": float(max(r["plan_cpu_s"] for r in rows)) if rows else float("nan"),
        "behaviors_mean": float(np.mean([r["behaviors"] for r in rows])) if rows else 0.0,
        "actions_mean": float(np.mean([r["actions"] for r in rows])) if rows else 0.0,
        "replans_mean": float(np.mean([r["replans"] for r in rows])) if rows else 0.0,
        "sim_time_s_mean": float(np.mean([r["sim_time_s"] for r in rows])) if rows else 0.0,
        "cpu_s_mean": float(np.mean([r["cpu_s"] for r in rows])) if rows else 0.0,
        "faults": list(cfg.faults),
        "thesis": THESIS,
        "output_last": rows[-1]["output"] if rows else {},
    }
