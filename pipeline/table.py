"""`make table`: the paper's Table 6.9 in miniature, the four GRPO settings each run by the demo pipeline.

    python -m pipeline.table [--output-dir runs/table] [--seeds 0 1 2] [--configs A.yaml B.yaml ...] [--force]

Each recipe runs into `<output-dir>/<domain>-<modality>/` (a complete setting is skipped on a rerun, as the demo
skips complete stages); `--seeds` reruns the shell-text recipe at those seeds (`shell-text-seed<S>/`, the
recipe's own seed is its main folder). Then `report.md`, `table.png` and `summary.json` are written from them.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

from common.cli import ArgumentParser, UsageError, add_output_dir, report_error
from common.files import write_json
from pipeline.config import ConfigError, load_config, setting_key

DEFAULT_CONFIGS = ("configs/demo.yaml", "configs/demo_shell_image.yaml", "configs/demo_chess_text.yaml",
                   "configs/demo_chess_image.yaml")
SETTINGS = ("shell-text", "shell-image", "chess-text", "chess-image")
SEED_SETTING = "shell-text"


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m pipeline.table", description=__doc__.splitlines()[0])
    parser.add_argument("--configs", nargs="+", default=list(DEFAULT_CONFIGS), help="demo recipes, one per setting")
    add_output_dir(parser, default="runs/table")
    parser.add_argument("--seeds", nargs="+", type=int, default=[],
                        help=f"seeds of the {SEED_SETTING} runs (default: the recipe's own seed)")
    parser.add_argument("--force", action="store_true", help="redo every stage of every setting")
    return parser


def plan(config_paths: list[str], output_dir: str, seeds: list[int]) -> tuple[dict[str, dict], dict[int, dict]]:
    """({setting: config}, {seed: shell-text config}) with each run's folder under output_dir; checked up front."""
    configs: dict[str, dict] = {}
    for path in config_paths:
        config = load_config(path)
        key = setting_key(config)
        if key in configs:
            raise ConfigError(f"{path}: a second recipe for {key}")
        config = load_config(path, {"output_dir": str(Path(output_dir) / key)})
        config["_recipe"] = str(path)
        configs[key] = config
    by_seed: dict[int, dict] = {}
    if not seeds and SEED_SETTING in configs:
        seeds = [configs[SEED_SETTING]["seed"]]  # the seeds entry then holds the recipe's own run
    if seeds:
        if SEED_SETTING not in configs:
            raise ConfigError(f"--seeds reruns the {SEED_SETTING} recipe, which --configs does not hold")
        recipe = configs[SEED_SETTING]["_recipe"]
        for seed in dict.fromkeys(seeds):
            if seed == configs[SEED_SETTING]["seed"]:
                by_seed[seed] = configs[SEED_SETTING]
            else:
                folder = Path(output_dir) / f"{SEED_SETTING}-seed{seed}"
                by_seed[seed] = {**load_config(recipe, {"seed": seed, "output_dir": str(folder)}), "_recipe": recipe}
    return configs, by_seed


def _without_private(config: dict) -> dict:
    return {key: value for key, value in config.items() if not key.startswith("_")}


def seed_entry(config: dict, summary: dict) -> dict:
    key = setting_key(config)
    return {"seed": config["seed"], "output_dir": config["output_dir"],
            "accuracy": {stage: summary["accuracy"][stage][key] for stage in ("base", "sft", "grpo")},
            "held_out_accuracy": {stage: {k: v for k, v in summary["accuracy"][stage].items() if k != key}
                                  for stage in ("base", "sft", "grpo")},
            "grpo_vs_sft_p": summary["grpo_vs_sft_p"], "seconds": summary.get("seconds", {}),
            "machine": summary.get("machine")}


def seed_spread(entries: list[dict]) -> dict:
    """Mean, sample standard deviation, min and max over seeds of the trained modality's accuracy per stage."""
    spread = {}
    for stage in ("base", "sft", "grpo"):
        values = [entry["accuracy"][stage] for entry in entries]
        spread[stage] = {"mean": statistics.fmean(values), "std": statistics.stdev(values) if len(values) > 1 else 0.0,
                         "min": min(values), "max": max(values), "count": len(values)}
    return spread


def run(config_paths: list[str], output_dir: str, seeds: list[int], force: bool = False, log=None) -> dict:
    from pipeline import demo
    from pipeline.table_report import write_table
    from pipeline.targets import table_checks

    configs, by_seed = plan(config_paths, output_dir, seeds)
    summaries: dict[str, dict] = {}
    for key, config in configs.items():
        started = time.perf_counter()
        summaries[key] = demo.run(_without_private(config), force=force, log=log)
        (log or print)(f"{key}: {demo.headline(config, summaries[key])} ({time.perf_counter() - started:.0f} s)")
    seed_runs = {}
    for seed, config in by_seed.items():
        summary = summaries[SEED_SETTING] if config is configs[SEED_SETTING] else \
            demo.run(_without_private(config), force=force, log=log)
        seed_runs[str(seed)] = seed_entry(config, summary)
    result = {key: summaries[key] for key in SETTINGS if key in summaries}
    result.update({key: value for key, value in summaries.items() if key not in result})
    if seed_runs:
        result["seeds"] = {"setting": SEED_SETTING, "runs": seed_runs,
                           "spread": seed_spread(list(seed_runs.values()))}
    checks = table_checks(result)
    result["targets"] = {"met": sum(check["met"] for check in checks), "of": len(checks), "checks": checks}
    out = Path(output_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_json(out / "summary.json", result)
    write_table(out, result, {key: _without_private(config) for key, config in configs.items()})
    return result


def main(argv: list[str] | None = None) -> int:
    from data_gen.errors import DataGenError
    from pipeline.stages import StageError

    try:
        args = build_parser().parse_args(argv)
        plan(args.configs, args.output_dir, args.seeds)  # every recipe checked before the first one runs
    except (ConfigError, UsageError) as error:
        return report_error(error)
    try:
        run(args.configs, args.output_dir, args.seeds, force=args.force)
    except (StageError, DataGenError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(f"table in {Path(args.output_dir) / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
