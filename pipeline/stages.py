"""The demo's stages, each a function of the config that writes one folder under the output directory."""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from pipeline.config import setting_key
from sft_warmup.demonstrations import REWARD_FOR_DOMAIN
DEFAULT_OPTIM = "adafactor"  # the paper's optimizer; a recipe's grpo.optim is honoured


class StageError(RuntimeError):
    """A stage that did not produce its output; the message is one line."""


class Paths:
    def __init__(self, output_dir: str | Path, domain: str = "shell"):
        root = Path(output_dir)
        self.root = root
        self.domain = domain
        self.data = root / "data" / domain
        self.model = root / "model"
        self.perception = root / "perception"
        self.sft = root / "sft"
        self.grpo = root / "grpo"
        self.stage_configs = root / "stage_configs"
        self.markers = root / "stages"

    @classmethod
    def of(cls, config: dict) -> Paths:
        return cls(config["output_dir"], config["domain"])

    def eval_dir(self, stage: str) -> Path:
        return self.root / "eval" / stage


def generate_data(config: dict, paths: Paths) -> None:
    from data_gen.generate import generate_dataset

    data = config["data"]
    paths.data.parent.mkdir(parents=True, exist_ok=True)
    generate_dataset(config["domain"], paths.data, train=data["train"], validation=data["validation"],
                     test=data["test"], num_actions=data.get("trajectory_actions", data["num_actions"]),
                     seed=config["seed"], images="lazy",
                     image_size=data["image_size"], overwrite=True)


def build_model(config: dict, paths: Paths) -> None:
    import shutil

    from models.tiny import build_tiny_model

    if paths.model.exists():
        shutil.rmtree(paths.model)  # a stale model from other settings: build_tiny_model would reuse it
    model = config["model"]
    if model.get("path"):
        shutil.copytree(model["path"], paths.model)
        return
    build_tiny_model(paths.model, family=model["family"], size=model["size"], seed=config["seed"],
                     image_size=config["data"]["image_size"], image_tokens=model.get("image_tokens"))


def evaluate(config: dict, paths: Paths, model_dir: Path, stage: str) -> dict:
    """Both modalities on the test split (chain-of-thought, greedy); returns the evaluation's summary."""
    import shutil

    from evaluation import runner
    from evaluation.cli import build_config, build_parser

    out = paths.eval_dir(stage)
    if out.exists():
        shutil.rmtree(out)
    ev = config["evaluation"]
    argv = ["run", "--model", str(model_dir), "--output-dir", str(out),
            "--label", f"tiny {stage} (trained on {config['trained_modality']})",
            "--data", str(paths.data), "--domains", config["domain"], "--modalities", *ev["modalities"],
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


def _common(config: dict, paths: Paths, start: Path, out: Path) -> dict:
    data = config["data"]
    return {"model_name_or_path": str(start), "dataset_path": str(paths.data), "output_dir": str(out),
            "domain": config["domain"], "modality": config["trained_modality"], "num_actions": data["num_actions"],
            "image_size": data["image_size"], "seed": config["seed"]}


def sft_start(config: dict, paths: Paths) -> Path:
    """The warm-up starts from the perception stage's model when the recipe has one."""
    return paths.perception if "perception" in config else paths.model


def perception_config(config: dict, paths: Paths) -> dict:
    # the model and trainer_state.json (the loss curve) are saved in output_dir itself
    return {**config["perception"], **_common(config, paths, paths.model, paths.perception),
            "modality": "image", "task": "perception", "save_strategy": "no"}


def sft_config(config: dict, paths: Paths) -> dict:
    values = {**config["sft"], **_common(config, paths, sft_start(config, paths), paths.sft),
              "task": "tracking", "save_strategy": "no"}
    if "modality" in config["sft"]:  # a mixed warm-up (pipeline.config allows only `mixed` here)
        values["modality"] = config["sft"]["modality"]
    return values


def grpo_config(config: dict, paths: Paths) -> dict:
    return {"optim": DEFAULT_OPTIM, **config["grpo"], **_common(config, paths, paths.sft, paths.grpo),
            "reward_funcs": [REWARD_FOR_DOMAIN[config["domain"]]], "num_generations": 8,
            "save_strategy": "steps", "save_steps": config["grpo"]["max_steps"], "save_total_limit": 1,
            "save_only_model": True}


def _clear(folder: Path) -> None:
    import shutil

    if folder.exists():
        shutil.rmtree(folder)


def _run_sft(paths: Paths, name: str, values: dict, what: str) -> None:
    from sft_warmup.train import main

    _clear(Path(values["output_dir"]))
    path = _write_stage_config(paths, name, values)
    if main(["--config", str(path)]) != 0:
        raise StageError(f"{what} failed (config {path})")


def train_perception(config: dict, paths: Paths) -> None:
    _run_sft(paths, "perception", perception_config(config, paths), "perception warm-up")


def train_sft(config: dict, paths: Paths) -> None:
    _run_sft(paths, "sft", sft_config(config, paths), "SFT warm-up")


def train_grpo(config: dict, paths: Paths) -> None:
    from grpo import train

    _clear(paths.grpo)
    path = _write_stage_config(paths, "grpo", grpo_config(config, paths))
    if train.main(["--config", str(path)]) != 0:
        raise StageError(f"GRPO failed (config {path})")


def trainer_log(run_dir: Path) -> list[dict]:
    """log_history of a trainer's output folder, or of its last checkpoint ([] when there is none)."""
    if (run_dir / "trainer_state.json").is_file():
        return json.loads((run_dir / "trainer_state.json").read_text()).get("log_history", [])
    states = sorted(run_dir.glob("checkpoint-*/trainer_state.json"), key=lambda p: int(p.parent.name.split("-")[1]))
    if not states:
        return []
    return json.loads(states[-1].read_text()).get("log_history", [])


def _records(paths: Paths, stage: str, key: str) -> list[dict]:
    """The latest record of each example of one evaluated setting, in selection order."""
    from evaluation.responses import read_records
    from evaluation.settings import file_stem

    records, _ = read_records(paths.eval_dir(stage) / "responses" / f"{file_stem(key)}.jsonl")
    latest = {int(r["index"]): r for r in records}
    return [record for _, record in sorted(latest.items())]


def example_scores(paths: Paths, stage: str, key: str) -> dict[str, dict]:
    """Per-example scores of one evaluated setting (score_example's keys), keyed by example id."""
    return {str(r["example_id"]): dict(r.get("scores") or {}) for r in _records(paths, stage, key)}


def outcomes(paths: Paths, stage: str, key: str) -> dict[str, bool]:
    """Per-example correctness (shell accuracy 1, chess per-square accuracy 1), keyed by example id."""
    return {example: scores.get("accuracy", 0.0) >= 1.0
            for example, scores in example_scores(paths, stage, key).items()}


def game_start_baseline(paths: Paths, stage: str, key: str) -> dict:
    """The game-start baseline (predict the initial board) on the very rows this stage was evaluated on."""
    from rewards.baselines import game_start_baseline as baseline

    rows = [{"initial_state": r["initial_state"], "final_state": r["target"]} for r in _records(paths, stage, key)]
    return baseline(rows)


def sample_responses(paths: Paths, stage: str, key: str, count: int | None) -> list[dict]:
    """The first `count` (None: all) scored responses of one evaluated setting, in selection order."""
    from evaluation.responses import read_records
    from evaluation.settings import file_stem

    records, _ = read_records(paths.eval_dir(stage) / "responses" / f"{file_stem(key)}.jsonl")
    return [{"example_id": r["example_id"], "target": r.get("target"), "actions": r.get("actions"),
             "initial_state": r.get("initial_state"), "response": r.get("response", ""),
             "scores": r.get("scores") or {},
             "correct": bool(r.get("scores", {}).get("accuracy", 0.0) >= 1.0)} for r in records[:count]]


def describe(config: dict) -> dict:
    """What a stage's output says about the setting it belongs to."""
    return {"setting": setting_key(config), "domain": config["domain"],
            "trained_modality": config["trained_modality"], "num_actions": config["data"]["num_actions"],
            "seed": config["seed"]}
