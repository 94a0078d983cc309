"""The ``bttamp`` command: run experiments from configs, list them, show resolved configs."""

from __future__ import annotations

import argparse
import ast
import importlib
import importlib.util
import os
import sys
import time

__all__ = ["main"]


def _summary(module: str) -> str:
    """First docstring line of a module, read without importing it (keeps --help fast)."""
    if module in sys.modules:
        doc = sys.modules[module].__doc__ or ""
    else:
        spec = importlib.util.find_spec(module)
        if spec is None or spec.origin is None:
            return "(module not found)"
        with open(spec.origin) as f:
            doc = ast.get_docstring(ast.parse(f.read())) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def _experiment_list() -> str:
    from bttamp.experiments import EXPERIMENTS

    width = max(map(len, EXPERIMENTS))
    return "\n".join(f"  {n:<{width}}  {_summary(m)}" for n, m in sorted(EXPERIMENTS.items()))


def _setup_jax() -> None:
    """CPU-deadlock workaround and a persistent compile cache (DESIGN.md, known pitfalls)."""
    flag = "--xla_cpu_enable_concurrency_optimized_scheduler=false"
    if flag.split("=")[0] not in os.environ.get("XLA_FLAGS", ""):
        os.environ["XLA_FLAGS"] = f"{os.environ.get('XLA_FLAGS', '')} {flag}".strip()
    import jax

    cache = os.environ.get("JAX_COMPILATION_CACHE_DIR", os.path.expanduser("~/.cache/bttamp/jax"))
    jax.config.update("jax_compilation_cache_dir", cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)


def _cmd_run(args) -> int:
    from bttamp.config import load_config, to_yaml
    from bttamp.experiments import EXPERIMENTS
    from bttamp.results import RunDir

    cfg = load_config(args.config, args.overrides)
    _setup_jax()
    import jax

    out = RunDir(cfg, overwrite=args.overwrite)
    print(f"bttamp: {cfg.experiment} -> {out.path}  (jax {jax.__version__}, "
          f"{jax.devices()[0].platform})", flush=True)  # fmt: skip
    if args.verbose:
        print(to_yaml(cfg))
    module = importlib.import_module(EXPERIMENTS[cfg.experiment])
    start = time.perf_counter()
    metrics = module.run(cfg, out)
    metrics = {**metrics, "wall_time_s": round(time.perf_counter() - start, 2),
               "device": str(jax.devices()[0])}  # fmt: skip
    out.save_metrics(metrics)
    for k, v in metrics.items():
        print(f"  {k}: {v}")
    print(f"bttamp: wrote {sorted(p.name for p in out.path.iterdir())}")
    return 0


def _cmd_list(args) -> int:
    print(_experiment_list())
    return 0


def _cmd_show(args) -> int:
    from bttamp.config import load_config, to_yaml

    print(to_yaml(load_config(args.config, args.overrides)), end="")
    return 0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bttamp",
        description="Task and motion planning with behavior trees (JAX + MuJoCo MJX).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="experiments:\n"
        + _experiment_list()
        + "\n\nexample:\n  bttamp run configs/push_demo.yaml magnitudes=[0.2,0.4] chunk_size=4",
    )
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run an experiment config; writes results/<experiment>/<run>/")
    run.add_argument("config", help="YAML file under configs/")
    run.add_argument("overrides", nargs="*", help="key=value (dotted keys for sections)")
    run.add_argument("--overwrite", action="store_true", help="replace a run of another config")
    run.add_argument("-v", "--verbose", action="store_true", help="print the resolved config")
    run.set_defaults(func=_cmd_run)
    lst = sub.add_parser("list", help="list the experiments")
    lst.set_defaults(func=_cmd_list)
    show = sub.add_parser("show", help="print a config with overrides and defaults resolved")
    show.add_argument("config")
    show.add_argument("overrides", nargs="*")
    show.set_defaults(func=_cmd_show)
    return parser


def main(argv: list[str] | None = None) -> int:
    from bttamp.config import ConfigError
    from bttamp.results import RunExistsError
    from bttamp.sim.assets import AssetError
    from bttamp.sweep import SweepError

    parser = _parser()
    # Flags may come after the overrides (``run CONFIG a=1 --overwrite b=2``).
    args, extra = parser.parse_known_args(argv)
    stray = [e for e in extra if "=" not in e or e.startswith("-")]
    if stray or (extra and not hasattr(args, "overrides")):
        parser.error(f"unrecognized arguments: {' '.join(stray or extra)}")
    if extra:
        args.overrides = [*args.overrides, *extra]
    try:
        return args.func(args)
    except (ConfigError, RunExistsError, SweepError, AssetError) as e:
        print(f"bttamp: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
