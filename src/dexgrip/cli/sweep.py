"""``dexgrip sweep``: agents x hyper-parameters x seeds, in local processes or on Ray."""

from __future__ import annotations

import argparse
import importlib.util
import itertools
import json
import time
from concurrent.futures import as_completed
from dataclasses import replace
from pathlib import Path
from typing import Any

from dexgrip.cli._common import CliError, add_output_flags, echo, nonneg_int, positive_int
from dexgrip.constants import SKILLS

# the layers below are imported inside the commands: startup time (see dexgrip.cli)

EPILOG = """examples:
  dexgrip sweep --skill rotate_right --agents QLearning,SarsaLambda \\
      --grid alpha=0.1,0.3 --grid lam=0.5,0.9 --seeds 0,1,2 --episodes 300
  dexgrip sweep --orient --grid alpha=0.2,0.5 --grid epsilon=0.05,0.1 --seeds 0,1 --episodes 30
  dexgrip sweep --config sweep.toml --ray     # on a Ray cluster (pip install "dexgrip[ray]")
  dexgrip sweep --out runs/sw --resume        # finish an interrupted sweep (same spec)

sweep.toml:
  [sweep]
  skill = "rotate_right"          # or: orient = true
  agents = ["QLearning", "Sarsa"]
  seeds = [0, 1]
  episodes = 300
  [sweep.grid]
  alpha = [0.1, 0.3]
"""

SWEEP_KEYS = ("skill", "orient", "agents", "seeds", "episodes", "eval_episodes", "grid", "options")


def add_parsers(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "sweep",
        help="agents x hyper-parameters x seeds in parallel (local processes or Ray)",
        description="Run every combination as a trial in its own folder (OUT/trial-NNN), then "
        "write OUT/sweep.csv and OUT/sweep.json (one row per trial: parameters and results). "
        "Skill trials train one skill (SkillTrainingConfig fields in --grid); high-level "
        "trials (--orient) run the high level over hand-coded or given options "
        "(OrientTrainingConfig fields in --grid).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    what = p.add_mutually_exclusive_group()
    what.add_argument("--skill", default=None, help="sweep over this skill's training")
    what.add_argument("--orient", action="store_true", default=None, help="sweep the high level")
    p.add_argument("--config", type=Path, default=None, help="TOML file with a [sweep] table")
    p.add_argument("--agents", default=None, help="comma list of algorithms (skill sweeps)")
    p.add_argument(
        "--grid",
        action="append",
        default=None,
        metavar="KEY=V1,V2",
        help="a hyper-parameter and its values (repeatable)",
    )
    p.add_argument("--seeds", default=None, help="comma list of seeds (default 0)")
    p.add_argument("--episodes", type=nonneg_int, default=None, help="training episodes")
    p.add_argument("--eval-episodes", type=positive_int, default=None, help="greedy episodes")
    p.add_argument("--options", type=Path, default=None, help="options folder (orient sweeps)")
    p.add_argument("--workers", type=positive_int, default=2, help="local processes (2)")
    p.add_argument("--ray", action="store_true", help="run the trials as Ray tasks")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the sweep in --out with its stored spec; finished trials are kept",
    )
    add_output_flags(p, out_help="sweep folder (default runs/sweep-<timestamp>)")
    p.set_defaults(func=cmd_sweep)


def _parse_value(raw: str) -> Any:
    from dexgrip.training.config import tomllib

    try:
        return tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        return raw


def _spec(args: argparse.Namespace) -> dict[str, Any]:
    from dexgrip.training.config import load_toml

    spec: dict[str, Any] = {}
    if args.config is not None:
        data = load_toml(args.config)
        if set(data) != {"sweep"}:
            raise CliError(f"{args.config}: a sweep file has one [sweep] table, got {sorted(data)}")
        spec = dict(data["sweep"])
        unknown = set(spec) - set(SWEEP_KEYS)
        if unknown:
            raise CliError(
                f"{args.config}: unknown key(s) {sorted(unknown)} in [sweep]; known: "
                f"{', '.join(SWEEP_KEYS)}"
            )
    if args.skill is not None:
        spec["skill"], spec["orient"] = args.skill, False
    if args.orient:
        spec["orient"] = True
        spec.pop("skill", None)
    if args.agents is not None:
        spec["agents"] = [a.strip() for a in args.agents.split(",") if a.strip()]
    if args.seeds is not None:
        try:
            spec["seeds"] = [int(s) for s in args.seeds.split(",")]
        except ValueError:
            raise CliError(f"--seeds {args.seeds!r}: give integers, e.g. --seeds 0,1,2") from None
    for name in ("episodes", "eval_episodes"):
        if getattr(args, name) is not None:
            spec[name] = getattr(args, name)
    if args.options is not None:
        spec["options"] = str(args.options)
    grid = dict(spec.get("grid", {}))
    for item in args.grid or []:
        key, sep, values = item.partition("=")
        if not sep or not key.strip() or not values.strip():
            raise CliError(f"--grid {item!r}: use KEY=V1,V2, e.g. --grid alpha=0.1,0.3")
        grid[key.strip()] = [_parse_value(v.strip()) for v in values.split(",")]
    for k, v in grid.items():
        if not isinstance(v, list) or not v:
            raise CliError(f"grid.{k} must be a non-empty list of values")
    spec["grid"] = grid
    if not spec.get("orient") and not spec.get("skill"):
        raise CliError("say what to sweep: --skill NAME or --orient (or [sweep] in --config)")
    spec.setdefault("seeds", [0])
    return spec


def trials_of(spec: dict[str, Any]) -> list[dict[str, Any]]:
    """Every combination (agents x grid x seeds) as a dict of settings, validated."""
    from dexgrip.training.config import ConfigError, resolve

    keys = sorted(spec["grid"])
    combos = list(itertools.product(*(spec["grid"][k] for k in keys)))
    out = []
    if spec.get("orient"):
        if spec.get("agents"):
            raise CliError("--agents applies to skill sweeps; the high level is SMDPQLearning")
        for combo in combos:
            for seed in spec["seeds"]:
                out.append(
                    {"target": "orient", "seed": seed, **dict(zip(keys, combo, strict=True))}
                )
    else:
        skill = spec["skill"]
        if skill not in SKILLS:
            raise CliError(f"unknown skill {skill!r}; choose one of {', '.join(SKILLS)}")
        agents = spec.get("agents") or [None]
        for agent in agents:
            for combo in combos:
                for seed in spec["seeds"]:
                    t: dict[str, Any] = {"target": skill, "seed": seed}
                    if agent is not None:
                        t["algorithm"] = agent
                    t.update(zip(keys, combo, strict=True))
                    out.append(t)
    for t in out:  # check every trial's settings before anything runs
        try:
            resolve(_layer(t, spec), source="sweep")
        except ConfigError as exc:
            raise CliError(str(exc)) from None
    return out


def _layer(trial: dict[str, Any], spec: dict[str, Any]) -> dict[str, Any]:
    params = {k: v for k, v in trial.items() if k not in ("target", "seed")}
    layer: dict[str, Any] = {"run": {"seed": trial["seed"]}}
    if trial["target"] == "orient":
        layer["run"]["skills"] = spec.get("options") or "hand-coded"
        layer["orient"] = dict(params)
        for name in ("episodes", "eval_episodes"):
            if name in spec:
                layer["orient"][name] = spec[name]
    else:
        layer["skill"] = dict(params)
        if "episodes" in spec:
            layer["skill"]["episodes"] = spec["episodes"]
        layer["skill"].setdefault("max_actions", 0)  # the spec's episodes decide
    return layer


def run_trial(trial: dict[str, Any], spec: dict[str, Any], folder: str) -> dict[str, Any]:
    """One trial into ``folder``; returns its parameters and results (process/Ray entry)."""

    from dexgrip.training.config import resolve
    from dexgrip.training.pipeline import run_pipeline
    from dexgrip.training.run_folder import atomic_write_json
    from dexgrip.training.skill_eval import EVAL_SEED_OFFSET, evaluate_skill, evaluation_starts
    from dexgrip.training.skill_trainer import train_skill, write_skill_files

    cfg = resolve(_layer(trial, spec), source="sweep")
    out = Path(folder)
    t0 = time.perf_counter()
    if trial["target"] == "orient":
        s = run_pipeline(out, cfg, force=True, quiet=True, command="dexgrip sweep", plots=False)
        result = {
            k: s[k]
            for k in (
                "success_rate",
                "median_high_level_actions",
                "median_low_level_actions",
                "drop_rate",
                "robust_after",
                "stable_after",
            )
        }
    else:
        skill = trial["target"]
        scfg = replace(cfg.skill_config(skill), seed=trial["seed"])
        out.mkdir(parents=True, exist_ok=True)
        res = train_skill(skill, scfg)

        def skill_record() -> dict[str, Any]:
            m = evaluate_skill(
                skill,
                res.agent,
                int(spec.get("eval_episodes", 10)),
                seed=scfg.seed + EVAL_SEED_OFFSET,
                **evaluation_starts(scfg),
            )
            tail = res.episodes.reward_per_step[-25:]
            return {
                "final_reward_per_step": float(tail.mean()) if tail.size else float("nan"),
                "eval_reward_per_step": m.reward_per_step,
                "eval_success_rate": m.success_rate,
                "eval_drop_rate": m.drop_rate,
                "progress_per_action": m.progress_per_action,
                "env_steps": res.env_steps,
            }

        # the one writer of a trained skill: SKILL.npz, SKILL.csv, then SKILL.json
        _, result = write_skill_files(out, res, skill_record)
    row = {**trial, **result, "wall_seconds": time.perf_counter() - t0, "folder": out.name}
    atomic_write_json(out / "result.json", row)
    return row


#: Flags that define the sweep (not allowed with --resume, which takes the stored spec).
SPEC_FLAGS = (
    "skill",
    "orient",
    "config",
    "agents",
    "grid",
    "seeds",
    "episodes",
    "eval_episodes",
    "options",
)


def _resumed(out: Path | None, args: argparse.Namespace) -> tuple[dict[str, Any], list[Any]]:
    """The stored spec and trials of the sweep in ``out`` (for ``--resume``)."""
    given = ["--" + f.replace("_", "-") for f in SPEC_FLAGS if getattr(args, f, None) is not None]
    if given:
        raise CliError(f"--resume takes the stored spec; drop {', '.join(given)}")
    if out is None:
        raise CliError("--resume needs --out, the folder of the sweep to continue")
    path = out / "spec.json"
    try:
        stored = json.loads(path.read_text())
        spec, trials = stored["spec"], stored["trials"]
    except FileNotFoundError:
        raise CliError(f"{path} not found: --out is not a sweep folder") from None
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise CliError(f"{path} is damaged ({exc}); start the sweep again with --force") from None
    if not isinstance(trials, list) or trials != trials_of(spec):
        raise CliError(f"{path}: its trials do not follow from its spec; start again with --force")
    return spec, trials


def _finished(trial: dict[str, Any], folder: str) -> dict[str, Any] | None:
    """The stored result row of a finished trial, or None if it has not finished."""
    path = Path(folder) / "result.json"
    if not path.is_file():
        return None
    try:
        row = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise CliError(f"{path} is damaged ({exc}); delete it to run that trial again") from None
    if not isinstance(row, dict) or any(row.get(k) != v for k, v in trial.items()):
        raise CliError(f"{path} belongs to another trial; delete it to run this one again")
    return row


def cmd_sweep(args: argparse.Namespace) -> int:
    """Run the sweep (or the unfinished trials of ``--resume``) and write the table."""
    from tqdm.auto import tqdm

    from dexgrip.training.run_folder import (
        RunFolder,
        atomic_write_csv,
        atomic_write_json,
        default_run_dir,
    )

    if args.ray:
        if importlib.util.find_spec("ray") is None:
            raise CliError('--ray needs Ray: pip install "dexgrip[ray]"')
    if args.resume:
        if args.force:
            raise CliError("--resume and --force contradict each other; give one")
        spec, trials = _resumed(args.out, args)
        out = args.out
    else:
        spec = _spec(args)
        trials = trials_of(spec)
        out = args.out or default_run_dir(Path("runs") / "sweep")
        RunFolder(out).prepare(force=args.force)
        atomic_write_json(out / "spec.json", {"spec": spec, "trials": trials})
    folders = [str(out / f"trial-{i:03d}") for i in range(len(trials))]
    rows: list[dict[str, Any]] = []
    todo: list[tuple[dict[str, Any], str]] = []
    for t, f in zip(trials, folders, strict=True):
        row = _finished(t, f) if args.resume else None
        if row is None:
            todo.append((t, f))
        else:
            rows.append(row)
    if args.resume:
        echo(f"resuming {out}: {len(rows)} of {len(trials)} trials done, {len(todo)} to run")
    bar = tqdm(total=len(trials), initial=len(rows), desc="sweep", unit="trial", disable=args.quiet)
    try:
        if args.ray:
            rows += _run_ray([t for t, _ in todo], spec, [f for _, f in todo], bar)
        elif args.workers == 1:
            for t, f in todo:
                rows.append(run_trial(t, spec, f))
                bar.update(1)
        else:
            from dexgrip.training.workers import worker_pool

            with worker_pool(args.workers) as pool:
                futs = [pool.submit(run_trial, t, spec, f) for t, f in todo]
                for fut in as_completed(futs):
                    rows.append(fut.result())
                    bar.update(1)
    finally:
        bar.close()
    rows.sort(key=lambda r: r["folder"])
    columns = list(dict.fromkeys(k for r in rows for k in r))
    cells = ([("" if r.get(c) is None else r[c]) for c in columns] for r in rows)
    atomic_write_csv(out / "sweep.csv", columns, cells)
    atomic_write_json(out / "sweep.json", rows)
    metric = "success_rate" if spec.get("orient") else "final_reward_per_step"
    for r in sorted(rows, key=lambda r: -(r.get(metric) or float("-inf"))):
        params = {k: v for k, v in r.items() if k not in ("folder", "wall_seconds", "target")}
        params = {k: v for k, v in params.items() if k in trials[0] or k == "algorithm"}
        echo(f"{r['folder']}  {metric}={r.get(metric):.4g}  {json.dumps(params)}")
    echo(f"sweep table: {out / 'sweep.csv'}")
    return 0


def _run_ray(
    trials: list[dict[str, Any]], spec: dict[str, Any], folders: list[str], bar: Any
) -> list[dict[str, Any]]:
    try:
        import ray
    except ImportError:
        raise CliError('--ray needs Ray: pip install "dexgrip[ray]"') from None
    if not ray.is_initialized():
        ray.init(ignore_reinit_error=True)  # RAY_ADDRESS=... joins a cluster
    task = ray.remote(run_trial)
    pending = [task.remote(t, spec, f) for t, f in zip(trials, folders, strict=True)]
    rows = []
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        rows.extend(ray.get(done))
        bar.update(len(done))
    return rows
