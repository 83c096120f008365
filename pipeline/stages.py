"""The demo's stages, each a function of the config that writes one folder under the output directory."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

DOMAIN = "shell"


class StageError(RuntimeError):
    """A stage that did not produce its output; the message is one line."""


class Paths:
    def __init__(self, output_dir: str | Path):
        root = Path(output_dir)
        self.root = root
        self.data = root / "data" / DOMAIN
        self.model = root / "model"
        self.sft = root / "sft"
        self.grpo = root / "grpo"
        self.stage_configs = root / "stage_configs"
        self.markers = root / "stages"

    def eval_dir(self, stage: str) -> Path:
        return self.root / "eval" / stage


def generate_data(config: dict, paths: Paths) -> None:
    from data_gen.generate import generate_dataset

    data = config["data"]
    paths.data.parent.mkdir(parents=True, exist_ok=True)
    generate_dataset(DOMAIN, paths.data, train=data["train"], validation=data["validation"], test=data["test"],
                     num_actions=data["num_actions"], seed=config["seed"], images="lazy",
                     image_size=data["image_size"], overwrite=True)


def build_model(config: dict, paths: Paths) -> None:
    import shutil

    from models.tiny import build_tiny_model

    if paths.model.exists():
        shutil.rmtree(paths.model)  # a stale model from other settings: build_tiny_model would reuse it
    if config["model"].get("path"):
        shutil.copytree(config["model"]["path"], paths.model)
        return
    build_tiny_model(paths.model, family=config["model"]["family"], size=config["model"]["size"], seed=config["seed"])


def evaluate(config: dict, paths: Paths, model_dir: Path, stage: str) -> dict:
    """Both modalities on the test split (chain-of-thought, greedy); returns the evaluation's summary."""
    import shutil

    from evaluation import runner
    from evaluation.cli import build_config, build_parser

    out = paths.eval_dir(stage)
    if out.exists():
        shutil.rmtree(out)
    ev = config["evaluation"]
    argv = ["run", "--model", str(model_dir), "--output", str(out), "--label", f"tiny {stage}",
            "--data", str(paths.data), "--domains", DOMAIN, "--modalities", *ev["modalities"],
            "--prompt", "chain-of-thought", "--num-actions", str(config["data"]["num_actions"]),
            "--limit", str(ev["limit"]), "--batch-size", str(ev["batch_size"]),
            "--max-new-tokens", str(ev["max_new_tokens"]), "--dtype", "float32"]
    summary = runner.run(build_config(build_parser().parse_args(argv)))
    failed = sum(entry.get("errors", 0) for key, entry in summary.items() if key != "baselines")
    if failed:
        raise StageError(f"evaluation of {stage}: {failed} examples failed (see {out}/responses)")
    return summary


def _write_stage_config(paths: Paths, name: str, values: dict) -> Path:
    paths.stage_configs.mkdir(parents=True, exist_ok=True)
    path = paths.stage_configs / f"{name}.yaml"
    path.write_text(yaml.safe_dump(values, sort_keys=True))
    return path


def sft_config(config: dict, paths: Paths) -> dict:
    data = config["data"]
    return {**config["sft"], "model_name_or_path": str(paths.model), "dataset_path": str(paths.data),
            "output_dir": str(paths.sft), "domain": DOMAIN, "modality": config["trained_modality"],
            "num_actions": data["num_actions"], "image_size": data["image_size"], "seed": config["seed"],
            # the model and trainer_state.json (the loss curve) are saved in output_dir itself
            "save_strategy": "no"}


def grpo_config(config: dict, paths: Paths) -> dict:
    data = config["data"]
    return {**config["grpo"], "model_name_or_path": str(paths.sft), "dataset_path": str(paths.data),
            "output_dir": str(paths.grpo), "domain": DOMAIN, "modality": config["trained_modality"],
            "num_actions": data["num_actions"], "image_size": data["image_size"], "seed": config["seed"],
            "reward_funcs": ["shell_binary"], "num_generations": 8, "optim": "adafactor",
            "save_strategy": "steps", "save_steps": config["grpo"]["max_steps"], "save_total_limit": 1,
            "save_only_model": True}


def _clear(folder: Path) -> None:
    import shutil

    if folder.exists():
        shutil.rmtree(folder)


def train_sft(config: dict, paths: Paths) -> None:
    from sft_warmup.train import main

    _clear(paths.sft)
    path = _write_stage_config(paths, "sft", sft_config(config, paths))
    if main(["--config", str(path)]) != 0:
        raise StageError(f"SFT warm-up failed (config {path})")


def train_grpo(config: dict, paths: Paths) -> None:
    from grpo import train

    _clear(paths.grpo)
    path = _write_stage_config(paths, "grpo", grpo_config(config, paths))
    try:
        train.main(["--config", str(path)])
    except SystemExit as exit_:
        if exit_.code not in (0, None):
            raise StageError(f"GRPO failed (config {path})") from None


def trainer_log(run_dir: Path) -> list[dict]:
    """log_history of a trainer's output folder, or of its last checkpoint ([] when there is none)."""
    if (run_dir / "trainer_state.json").is_file():
        return json.loads((run_dir / "trainer_state.json").read_text()).get("log_history", [])
    states = sorted(run_dir.glob("checkpoint-*/trainer_state.json"), key=lambda p: int(p.parent.name.split("-")[1]))
    if not states:
        return []
    return json.loads(states[-1].read_text()).get("log_history", [])


def outcomes(paths: Paths, stage: str, key: str) -> dict[str, bool]:
    """Per-example correctness of one evaluated setting, keyed by example id."""
    from evaluation.responses import read_records
    from evaluation.settings import file_stem

    records, _ = read_records(paths.eval_dir(stage) / "responses" / f"{file_stem(key)}.jsonl")
    latest = {int(r["index"]): r for r in records}
    return {str(r["example_id"]): bool(r.get("scores", {}).get("accuracy", 0.0) >= 1.0)
            for _, r in sorted(latest.items())}


def sample_responses(paths: Paths, stage: str, key: str, count: int | None) -> list[dict]:
    """The first `count` (None: all) scored responses of one evaluated setting, in selection order."""
    from evaluation.responses import read_records
    from evaluation.settings import file_stem

    records, _ = read_records(paths.eval_dir(stage) / "responses" / f"{file_stem(key)}.jsonl")
    return [{"example_id": r["example_id"], "target": r.get("target"), "actions": r.get("actions"),
             "initial_state": r.get("initial_state"), "response": r.get("response", ""),
             "correct": bool(r.get("scores", {}).get("accuracy", 0.0) >= 1.0)} for r in records[:count]]
