"""run_info.json: what produced a run folder (config, code version, package versions, data fingerprints)."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from common.files import write_json

PACKAGES = (
    "met-grpo", "torch", "transformers", "trl", "peft", "accelerate", "datasets", "chess", "pillow",
    "numpy", "tokenizers", "vllm", "deepspeed", "bitsandbytes",
)


def _git(*args: str) -> str | None:
    repo = Path(__file__).resolve().parent.parent
    try:
        result = subprocess.run(["git", *args], cwd=repo, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() if result.returncode == 0 else None


def git_state() -> dict:
    commit = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain", "--untracked-files=no") if commit else None
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def package_versions() -> dict:
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return versions


def dataset_fingerprint(dataset):
    """A datasets.Dataset/DatasetDict fingerprint, a mapping of them, or a value given as is."""
    if dataset is None:
        return None
    if hasattr(dataset, "_fingerprint"):
        return dataset._fingerprint
    if isinstance(dataset, dict) or hasattr(dataset, "items"):
        return {str(name): dataset_fingerprint(value) for name, value in dataset.items()}
    if isinstance(dataset, (list, tuple)):
        return [dataset_fingerprint(value) for value in dataset]
    return dataset if isinstance(dataset, (str, int, float, bool)) else repr(dataset)


def world_size() -> int:
    """Processes taking part in the run: the initialised process group's size, else torchrun's WORLD_SIZE, else 1."""
    try:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            return dist.get_world_size()
    except ImportError:
        pass
    try:
        return max(1, int(os.environ.get("WORLD_SIZE", "1")))
    except ValueError:
        return 1


def _jsonable(value):
    return json.loads(json.dumps(value, default=str))


def write_run_info(out_dir, config: dict, dataset=None) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    info = {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "world_size": world_size(),
        "config": _jsonable(config),
        "git": git_state(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "packages": package_versions(),
        "dataset_fingerprint": dataset_fingerprint(dataset),
    }
    try:
        import torch

        info["cuda"] = torch.version.cuda if torch.cuda.is_available() else None
    except ImportError:
        pass
    return write_json(out_dir / "run_info.json", info)
