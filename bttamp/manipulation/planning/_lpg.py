"""LPG-td run directly: the binary shipped in the `up-lpg` wheel, without its UP wrapper.

The wrapper (`up_lpg.lpg_planner`) imports `pkg_resources`, which setuptools 81+ no longer
ships, so it cannot be imported here; the binary itself works. This adapter writes the problem
as PDDL with unified-planning's writer, runs `lpg -o domain -f problem -n 1 -out plan`, and
reads the POPF-style plan back.
"""

import importlib.util
import pathlib
import subprocess
import tempfile
import time

import unified_planning.model as upm
from unified_planning.io import PDDLWriter


def lpg_binary() -> pathlib.Path:
    """Returns the LPG-td binary of the installed `up-lpg` package.

    Raises:
      FileNotFoundError: up-lpg is not installed (pip install up-lpg==0.1.3).
    """
    spec = importlib.util.find_spec("up_lpg")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(
            "the LPG engine needs the up-lpg package (pip install up-lpg==0.1.3)"
        )
    path = pathlib.Path(spec.submodule_search_locations[0]) / "lpg"
    if not path.is_file():
        raise FileNotFoundError(f"no LPG binary at {path}")
    return path


def run_lpg(problem: upm.Problem, timeout: float, seed: int = 1) -> tuple[str | None, str, float]:
    """Runs LPG-td on `problem` (a local-search planner: `seed` fixes its random choices).

    Returns:
      (plan text or None if LPG found none, LPG's output, s of wall time).
    """
    writer = PDDLWriter(problem)
    with tempfile.TemporaryDirectory(prefix="bttamp_lpg_") as tmp:
        d, p, out = (pathlib.Path(tmp) / n for n in ("domain.pddl", "problem.pddl", "plan"))
        d.write_text(writer.get_domain())
        p.write_text(writer.get_problem())
        cmd = [
            str(lpg_binary()),
            "-o",
            str(d),
            "-f",
            str(p),
            "-n",
            "1",
            "-seed",
            str(seed),
            "-out",
            str(out),
        ]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=tmp)
            log = proc.stdout + proc.stderr
        except subprocess.TimeoutExpired:
            return None, f"LPG timed out after {timeout} s", time.perf_counter() - t0
        elapsed = time.perf_counter() - t0
        sols = sorted(pathlib.Path(tmp).glob("plan*.SOL"))
        return (sols[0].read_text() if sols else None), log, elapsed
