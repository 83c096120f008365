"""`make transfer`: does GRPO on text actions carry over to image actions, and which training recipe makes it?

    python -m pipeline.transfer --config configs/transfer.yaml [--output-dir runs/transfer] [--force]

The recipe file is a demo recipe (`pipeline.demo`: data, a tiny model, a perception warm-up that teaches it to read
one action image, an SFT warm-up on text, plain GRPO on text) plus a `transfer` section naming the recipes to
compare with that plain text GRPO. The demo pipeline runs the shared trunk into `<output>/trunk/`; each recipe then
trains from the trunk's models into `<output>/recipes/<name>/`, is evaluated on the same test examples in both
modalities (`<output>/eval/<name>/`) and has its representations compared (`<output>/representations/<name>/`).
`summary.json` holds one entry per recipe, `plain` included; `report.md` the table, the paired tests and the figures.

A recipe is one or more of, in this order:
- `warmup`: its own SFT warm-up (keys of the demo's `sft` section, plus modality/image_fraction/mix_per), from
  the perception warm-up's model;
- `grpo`: GRPO (keys of the demo's `grpo` section, plus modality/image_fraction/mix_per), from its own warm-up or
  the trunk's;
- `sft`: an SFT stage after the rest (keys of the `sft` section), from its own GRPO model or from the final model
  of the recipe named in `after` (`plain` is the trunk's GRPO).
Every stage records a marker; a rerun skips what is complete and unchanged (`--force` redoes everything).
"""

from __future__ import annotations

import copy
import hashlib
import json
import sys
import time
from pathlib import Path

import yaml

from common.cli import ArgumentParser, UsageError, report_error
from common.files import write_json
from pipeline.config import ConfigError, validate
from pipeline.stages import Paths, StageError

PLAIN = "plain"
RECIPE_KEYS = {"description", "data", "warmup", "grpo", "sft", "after"}
TRANSFER_KEYS = {"recipes", "representations"}
REPRESENTATION_KEYS = {"limit", "batch_size"}
# What a recipe may set in a stage on top of the demo's stage sections (the pipeline owns the rest of STAGE_OWNED).
MODALITY_KEYS = {"modality", "image_fraction", "mix_per"}
DEFAULT_REPRESENTATIONS = {"limit": 200, "batch_size": 25}


def build_parser() -> ArgumentParser:
    parser = ArgumentParser(prog="python -m pipeline.transfer", description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="configs/transfer.yaml", help="transfer recipe (YAML)")
    parser.add_argument("--output-dir", help="override the recipe's output_dir")
    parser.add_argument("--num-threads", type=int, help="override the recipe's num_threads (torch threads)")
    parser.add_argument("--force", action="store_true", help="redo every stage")
    return parser


# -- the recipe file ------------------------------------------------------------------------------------------------
def _check_stage(name: str, part: str, values, trunk_section: str) -> None:
    from pipeline.config import STAGE_OWNED, TRAINING_OWNED

    if not isinstance(values, dict):
        raise ConfigError(f"transfer.recipes.{name}.{part}: a mapping is required")
    owned = sorted((set(values) & (STAGE_OWNED | TRAINING_OWNED[trunk_section])) - MODALITY_KEYS)
    if owned:
        raise ConfigError(f"transfer.recipes.{name}.{part}.{owned[0]}: set by the pipeline, remove it")


def validate_transfer(transfer, config: dict) -> dict:
    if not isinstance(transfer, dict):
        raise ConfigError("transfer: a mapping with `recipes` is required")
    unknown = sorted(set(transfer) - TRANSFER_KEYS)
    if unknown:
        raise ConfigError(f"transfer.{unknown[0]}: unknown key (known: {', '.join(sorted(TRANSFER_KEYS))})")
    if config["trained_modality"] != "text":
        raise ConfigError("trained_modality: the transfer experiment trains on text and holds out images")
    if "perception" not in config:
        raise ConfigError("perception: the transfer experiment needs the perception warm-up (a model that can read "
                          "one action image, as a pretrained VLM can)")
    if sorted(config["evaluation"]["modalities"]) != ["image", "text"]:
        raise ConfigError("evaluation.modalities: the transfer experiment evaluates [text, image]")
    reps = {**DEFAULT_REPRESENTATIONS, **(transfer.get("representations") or {})}
    if set(reps) - REPRESENTATION_KEYS:
        raise ConfigError(f"transfer.representations.{sorted(set(reps) - REPRESENTATION_KEYS)[0]}: unknown key")
    for key in REPRESENTATION_KEYS:
        if not isinstance(reps[key], int) or reps[key] < (4 if key == "limit" else 1):
            raise ConfigError(f"transfer.representations.{key}: a positive integer is required (limit >= 4)")
    if reps["limit"] > config["data"]["test"]:
        raise ConfigError(f"transfer.representations.limit: more than data.test ({config['data']['test']})")
    recipes = transfer.get("recipes")
    if not isinstance(recipes, dict) or not recipes:
        raise ConfigError("transfer.recipes: a mapping of recipe names to recipes is required")
    if PLAIN in recipes:
        raise ConfigError(f"transfer.recipes.{PLAIN}: the plain text GRPO is the trunk's grpo section")
    for name, recipe in recipes.items():
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise ConfigError(f"transfer.recipes: {name!r} is not a plain name (letters, digits, - and _)")
        if not isinstance(recipe, dict):
            raise ConfigError(f"transfer.recipes.{name}: a mapping is required")
        unknown = sorted(set(recipe) - RECIPE_KEYS)
        if unknown:
            raise ConfigError(f"transfer.recipes.{name}.{unknown[0]}: unknown key (known: {', '.join(sorted(RECIPE_KEYS))})")
        if not {"warmup", "grpo", "sft"} & set(recipe):
            raise ConfigError(f"transfer.recipes.{name}: give at least one of warmup, grpo, sft")
        for part, section in (("warmup", "sft"), ("grpo", "grpo"), ("sft", "sft")):
            if part in recipe:
                _check_stage(name, part, recipe[part], section)
        if "after" in recipe:
            if "sft" not in recipe or {"warmup", "grpo"} & set(recipe):
                raise ConfigError(f"transfer.recipes.{name}.after: only for a recipe that is one sft stage")
            if recipe["after"] != PLAIN and recipe["after"] not in recipes:
                raise ConfigError(f"transfer.recipes.{name}.after: no recipe {recipe['after']!r}")
            if recipe["after"] == name:
                raise ConfigError(f"transfer.recipes.{name}.after: a recipe cannot start from itself")
    order = recipe_order(recipes)  # raises on a cycle
    return {"recipes": {name: recipes[name] for name in order}, "representations": reps}


def recipe_order(recipes: dict) -> list[str]:
    """Recipes in run order: one that starts `after` another comes after it."""
    order: list[str] = []

    def visit(name: str, seen: tuple) -> None:
        if name in order or name == PLAIN:
            return
        if name in seen:
            raise ConfigError(f"transfer.recipes.{name}.after: the recipes start from each other in a cycle")
        after = recipes[name].get("after")
        if after:
            visit(after, seen + (name,))
        order.append(name)

    for name in recipes:
        visit(name, ())
    return order


def load(path: str | Path, output_dir: str | None = None, num_threads: int | None = None) -> tuple[dict, dict, Path]:
    """(trunk demo config, checked transfer section, output folder) of a transfer recipe file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config: no such file {path}")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ConfigError(f"config: {path} is not valid YAML ({str(error).splitlines()[0]})") from None
    if not isinstance(raw, dict):
        raise ConfigError("the config must be a mapping")
    raw = dict(raw)
    transfer = raw.pop("transfer", None)
    if output_dir:
        raw["output_dir"] = output_dir
    if num_threads is not None:
        raw["num_threads"] = num_threads
    if not raw.get("output_dir"):
        raise ConfigError("output_dir: a path is required")
    root = Path(raw["output_dir"])
    raw["output_dir"] = str(root / "trunk")
    config = validate(raw)
    return config, validate_transfer(transfer, config), root


# -- stages ---------------------------------------------------------------------------------------------------------
class RecipePaths(Paths):
    """The trunk's data and models; this recipe's own warm-up, GRPO, SFT and evaluation folders."""

    def __init__(self, trunk: Paths, root: Path, name: str, recipe: dict):
        super().__init__(trunk.root, trunk.domain)
        own = root / "recipes" / name
        self.recipe_root = own
        self.stage_configs = own / "stage_configs"
        if "warmup" in recipe:
            self.sft = own / "warmup"
        self.grpo = own / "grpo"
        self.after_sft = own / "sft"
        self._eval_root = root / "eval"

    def eval_dir(self, stage: str) -> Path:
        return self._eval_root / stage


def _merged(section: dict, overrides: dict) -> dict:
    out = copy.deepcopy(section)
    out.update(copy.deepcopy(overrides))
    return out


def _with_modality(values: dict, overrides: dict) -> dict:
    values = dict(values)
    for key in MODALITY_KEYS & set(overrides):
        values[key] = overrides[key]
    return values


def recipe_stages(recipe: dict) -> list[str]:
    return [part for part in ("warmup", "grpo", "sft") if part in recipe]


def run_recipe_stage(part: str, name: str, recipe: dict, config: dict, paths: RecipePaths,
                     start_after: Path | None) -> None:
    """One training stage of a recipe; `start_after` is the model an `after` recipe's SFT starts from."""
    from pipeline import stages

    if part == "warmup":
        section = _merged(config["sft"], {k: v for k, v in recipe["warmup"].items() if k not in MODALITY_KEYS})
        values = _with_modality(stages.sft_config({**config, "sft": section}, paths), recipe["warmup"])
        stages._run_sft(paths, "warmup", values, f"{name}: warm-up")
    elif part == "grpo":
        section = _merged(config["grpo"], {k: v for k, v in recipe["grpo"].items() if k not in MODALITY_KEYS})
        values = _with_modality(stages.grpo_config({**config, "grpo": section}, paths), recipe["grpo"])
        if "save_steps" in values:
            values["save_steps"] = section["max_steps"]
        stages._clear(paths.grpo)
        path = stages._write_stage_config(paths, "grpo", values)
        from grpo import train

        if train.main(["--config", str(path)]) != 0:
            raise StageError(f"{name}: GRPO failed (config {path})")
    else:
        start = start_after if start_after is not None else paths.grpo
        section = {k: v for k, v in recipe["sft"].items() if k not in MODALITY_KEYS}
        values = {**section, **stages._common(config, paths, start, paths.after_sft), "task": "tracking",
                  "save_strategy": "no"}
        stages._run_sft(paths, "sft", _with_modality(values, recipe["sft"]), f"{name}: SFT")


def represent(config: dict, transfer: dict, trunk: Paths, model_dir: Path, out: Path) -> dict:
    from evaluation.cli import build_parser as evaluation_parser
    from evaluation.represent import run

    reps = transfer["representations"]
    args = evaluation_parser().parse_args([
        "represent", "--model", str(model_dir), "--data", str(trunk.data), "--domain", config["domain"],
        "--limit", str(reps["limit"]), "--num-actions", str(config["data"]["num_actions"]),
        "--batch-size", str(reps["batch_size"]), "--dtype", "float32", "--seed", str(config["seed"]),
        "--output", str(out), "--overwrite", "--no-progress"])
    return run(args)


# -- the run --------------------------------------------------------------------------------------------------------
def _fingerprint(*parts) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _marker_path(root: Path, stage: str) -> Path:
    return root / "stages" / f"{stage.replace('/', '__')}.json"


def _fresh(root: Path, stage: str, fingerprint: str) -> dict | None:
    try:
        marker = json.loads(_marker_path(root, stage).read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return marker if marker.get("fingerprint") == fingerprint else None


def _mark(root: Path, stage: str, fingerprint: str, seconds: float) -> None:
    _marker_path(root, stage).parent.mkdir(parents=True, exist_ok=True)
    write_json(_marker_path(root, stage), {"fingerprint": fingerprint, "seconds": round(seconds, 1)})


def run(config: dict, transfer: dict, root: Path, force: bool = False, log=None) -> dict:
    """The trunk (pipeline.demo), then every recipe's stages, evaluations and representations; the report."""
    from tqdm.auto import tqdm

    from common.machine import machine_description
    from pipeline import demo, stages
    from pipeline.transfer_report import write_transfer_report

    log = log or tqdm.write
    root.mkdir(parents=True, exist_ok=True)
    trunk_summary = demo.run(config, force=force, log=log)
    trunk = Paths.of(config)
    seconds = {f"trunk/{stage}": value for stage, value in trunk_summary["seconds"].items() if stage != "total"}
    rerun: set[str] = set()

    def step(stage: str, fingerprint: str, depends: list[str], action) -> None:
        marker = None if force or rerun & set(depends) else _fresh(root, stage, fingerprint)
        if marker:
            seconds[stage] = marker["seconds"]
            log(f"transfer {stage}: already complete, skipped (use --force to redo)")
            return
        rerun.add(stage)
        _marker_path(root, stage).unlink(missing_ok=True)
        log(f"transfer {stage}: running")
        begun = time.perf_counter()
        action()
        seconds[stage] = round(time.perf_counter() - begun, 1)
        _mark(root, stage, fingerprint, seconds[stage])
        log(f"transfer {stage}: done in {seconds[stage]:.1f} s")

    # A trunk stage that ran again (same settings, new weights) must rerun what starts from it: its marker,
    # rewritten with the new run's seconds, is part of what the recipe stages' fingerprints hash.
    trunk_ids = {stage: _fingerprint(demo.read_marker(trunk, stage)) for stage in ("perception", "sft", "grpo")}
    step("representations/sft", _fingerprint(trunk_ids["sft"], transfer["representations"]), [],
         lambda: represent(config, transfer, trunk, trunk.sft, root / "representations" / "sft"))
    step(f"representations/{PLAIN}", _fingerprint(trunk_ids["grpo"], transfer["representations"]), [],
         lambda: represent(config, transfer, trunk, trunk.grpo, root / "representations" / PLAIN))
    prints = {PLAIN: trunk_ids["grpo"]}
    finals = {PLAIN: trunk.grpo}
    last_stage = {PLAIN: None}
    for name, recipe in transfer["recipes"].items():
        paths = RecipePaths(trunk, root, name, recipe)
        after = recipe.get("after")
        fingerprint = prints[after] if after else trunk_ids["perception" if "warmup" in recipe else "sft"]
        previous = [last_stage[after]] if after and last_stage[after] else []
        for part in recipe_stages(recipe):
            fingerprint = _fingerprint(fingerprint, part, recipe[part], config["seed"], config["data"],
                                       config["grpo"] if part == "grpo" else config["sft"])
            stage = f"{name}/{part}"
            step(stage, fingerprint, previous,
                 lambda part=part, paths=paths, recipe=recipe, name=name, after=after:
                 run_recipe_stage(part, name, recipe, config, paths, finals[after] if after else None))
            previous = [stage]
        prints[name], last_stage[name] = fingerprint, previous[0]
        finals[name] = paths.after_sft if "sft" in recipe else paths.grpo
        step(f"{name}/eval", _fingerprint(fingerprint, config["evaluation"]), previous,
             lambda paths=paths, name=name: stages.evaluate(config, paths, finals[name], name))
        step(f"{name}/representations", _fingerprint(fingerprint, transfer["representations"]), previous,
             lambda name=name: represent(config, transfer, trunk, finals[name], root / "representations" / name))
    seconds["total"] = round(sum(seconds.values()), 1)  # skipped stages count with their recorded seconds, as in the demo
    machine = {"start": trunk_summary["machine"]["start"], "end": machine_description(config["num_threads"])}
    summary = write_transfer_report(config, transfer, root, trunk, seconds, machine)
    write_json(root / "summary.json", summary)
    return summary


def main(argv: list[str] | None = None) -> int:
    from common.allocator import keep_freed_memory
    from data_gen.errors import DataGenError

    keep_freed_memory()
    try:
        args = build_parser().parse_args(argv)
        config, transfer, root = load(args.config, args.output_dir, args.num_threads)
    except (ConfigError, UsageError) as error:
        return report_error(error)
    try:
        summary = run(config, transfer, root, force=args.force)
    except (StageError, DataGenError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    print(summary["headline"] + f"; report in {root / 'report.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
