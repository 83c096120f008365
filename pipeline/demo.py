"""`make demo`: data -> tiny Gemma 3 VLM -> base eval -> [perception warm-up] -> SFT warm-up -> GRPO -> eval -> report.

    python -m pipeline.demo --config configs/demo.yaml [--force] [--seed S --output-dir runs/demo-seedS]

One pipeline for the paper's four GRPO settings: the recipe's `domain` (chess or shell) and `trained_modality`
(text or image) pick the data, the GRPO reward, the metrics and the report (configs/demo_<domain>_<modality>.yaml).

Each stage records a marker when its output is complete; a rerun skips those stages (and says so) unless the
settings that feed them changed or --force is given.
"""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

from common.cli import ArgumentParser, UsageError, add_output_dir, report_error
from common.files import write_json
from pipeline.config import ConfigError, load_config, setting_key
from pipeline.stages import Paths, StageError, describe

STAGES = ("data", "model", "eval_base", "perception", "sft", "eval_sft", "grpo", "eval_grpo", "report")
EVAL_STAGES = {"eval_base": "base", "eval_sft": "sft", "eval_grpo": "grpo"}


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m pipeline.demo", description=__doc__.splitlines()[0])
    parser.add_argument("--config", required=True, help="demo recipe (YAML)")
    parser.add_argument("--force", action="store_true", help="redo every stage")
    parser.add_argument("--seed", type=int, help="override the recipe's seed (data, model and training)")
    add_output_dir(parser, help="override the recipe's output_dir")
    parser.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE", dest="settings",
                        help="set one recipe value (YAML), e.g. --set sft.modality_batches=true; repeatable")
    return parser


# Which earlier stages each stage reads; a stage reruns when its inputs or any of these changed or reran.
DEPENDS = {"data": (), "model": (), "eval_base": ("data", "model"), "perception": ("data", "model"),
           "sft": ("data", "model", "perception"), "eval_sft": ("data", "sft"), "grpo": ("data", "sft"),
           "eval_grpo": ("data", "grpo")}


def stages_of(config: dict) -> tuple[str, ...]:
    """The recipe's stages in order: the perception warm-up only where the recipe has one."""
    return tuple(stage for stage in STAGES if stage != "perception" or "perception" in config)


def stage_inputs(config: dict) -> dict[str, dict]:
    """The settings each stage reads."""
    domain = config["domain"]
    common = {"seed": config["seed"], "domain": domain, "trained_modality": config["trained_modality"],
              "data": config["data"]}
    evaluation = {"domain": domain, "trained_modality": config["trained_modality"],
                  "evaluation": config["evaluation"], "data": config["data"]}
    return {
        "data": {"seed": config["seed"], "domain": domain, "data": config["data"]},
        "model": {"seed": config["seed"], "model": config["model"], "image_size": config["data"]["image_size"]},
        "eval_base": evaluation,
        "perception": {**common, "perception": config.get("perception")},
        "sft": {**common, "sft": config["sft"], "after_perception": "perception" in config},
        "eval_sft": evaluation,
        "grpo": {**common, "grpo": config["grpo"]},
        "eval_grpo": evaluation,
    }


def fingerprints(config: dict) -> dict[str, str]:
    """Hash of each stage's settings and of the fingerprints of the stages it reads."""
    inputs, result = stage_inputs(config), {}
    for stage in DEPENDS:
        upstream = [result.get(dep) for dep in DEPENDS[stage]]
        text = json.dumps([inputs[stage], upstream], sort_keys=True, default=str)
        result[stage] = hashlib.sha256(text.encode()).hexdigest()[:16]
    return result


def _marker(paths: Paths, stage: str) -> Path:
    return paths.markers / f"{stage}.json"


def read_marker(paths: Paths, stage: str) -> dict | None:
    try:
        return json.loads(_marker(paths, stage).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def write_marker(paths: Paths, stage: str, fingerprint: str, seconds: float, setting: dict | None = None) -> None:
    paths.markers.mkdir(parents=True, exist_ok=True)
    write_json(_marker(paths, stage), {"fingerprint": fingerprint, "seconds": round(seconds, 1), **(setting or {})})


def run_stage(stage: str, config: dict, paths: Paths) -> None:
    from pipeline import stages

    if stage == "data":
        stages.generate_data(config, paths)
    elif stage == "model":
        stages.build_model(config, paths)
    elif stage in EVAL_STAGES:
        name = EVAL_STAGES[stage]
        model_dir = {"base": paths.model, "sft": paths.sft, "grpo": paths.grpo}[name]
        stages.evaluate(config, paths, model_dir, name)
    elif stage == "perception":
        stages.train_perception(config, paths)
    elif stage == "sft":
        stages.train_sft(config, paths)
    elif stage == "grpo":
        stages.train_grpo(config, paths)


def run(config: dict, force: bool = False, log=None) -> dict:
    """Run (or resume) every stage and write the report; returns summary.json's content."""
    import torch
    from tqdm.auto import tqdm

    from common.allocator import keep_freed_memory
    from common.machine import machine_description
    from pipeline.report import write_report

    keep_freed_memory()
    log = log or tqdm.write  # keeps the stage messages off the progress bars
    torch.set_num_threads(config["num_threads"])
    machine = {"start": machine_description(config["num_threads"])}
    paths = Paths.of(config)
    prints = fingerprints(config)
    setting = describe(config)
    seconds: dict[str, float] = {}
    rerun: set[str] = set()
    bar = tqdm(stages_of(config), desc=setting_key(config), unit="stage")
    for stage in bar:
        bar.set_postfix_str(stage)
        marker = read_marker(paths, stage)
        fresh = stage != "report" and not force and marker and marker.get("fingerprint") == prints[stage]
        if fresh and not rerun & set(DEPENDS[stage]):
            seconds[stage] = marker["seconds"]
            log(f"{setting['setting']} stage {stage}: already complete, skipped (use --force to redo)")
            continue
        rerun.add(stage)
        log(f"{setting['setting']} stage {stage}: running")
        started = time.perf_counter()
        if stage == "report":
            seconds["report"] = 0.0
            machine["end"] = machine_description(config["num_threads"])
            summary = write_report(config, paths, seconds, machine)
            seconds["report"] = round(time.perf_counter() - started, 1)
        else:
            _marker(paths, stage).unlink(missing_ok=True)
            run_stage(stage, config, paths)
            seconds[stage] = round(time.perf_counter() - started, 1)
            write_marker(paths, stage, prints[stage], seconds[stage], setting)
        log(f"{setting['setting']} stage {stage}: done in {seconds[stage]:.1f} s")
    bar.close()
    summary["seconds"] = {**seconds, "total": round(sum(seconds.values()), 1)}
    summary["machine"] = machine
    write_json(paths.root / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    from data_gen.errors import DataGenError

    try:
        args = build_parser().parse_args(argv)
        config = load_config(args.config, {"seed": args.seed, "output_dir": args.output_dir}, args.settings)
    except (ConfigError, UsageError) as error:
        return report_error(error)
    try:
        summary = run(config, force=args.force)
    except (StageError, DataGenError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(headline(config, summary) + f"; {summary['seconds']['total']:.0f} s; "
          f"report in {Path(config['output_dir']) / 'report.md'}")
    return 0


def _percent(value) -> str:
    return "-" if value is None else f"{value:.1%}"


def headline(config: dict, summary: dict) -> str:
    """One line: the trained setting's main metric per stage and GRPO's p against the warm-up."""
    trained = setting_key(config)
    acc = summary["accuracy"]
    line = (f"{trained}: base {_percent(acc['base'][trained])}, after warm-up {_percent(acc['sft'][trained])}, "
            f"after GRPO {_percent(acc['grpo'][trained])}")
    if config["domain"] == "chess":
        changed = {stage: summary[stage][trained].get("changed_square_accuracy") for stage in ("sft", "grpo")}
        start = summary["grpo"]["game_start_baseline"].get("accuracy")
        line = (line.replace(":", " per square:", 1) + f" (changed squares {_percent(changed['sft'])} -> "
                f"{_percent(changed['grpo'])}; game start {_percent(start)})")
    return line + f" (GRPO vs warm-up p = {summary['grpo_vs_sft_p']:.2g})"


if __name__ == "__main__":
    sys.exit(main())
