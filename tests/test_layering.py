"""The layering of the packages, read from their import statements: which package may use which."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PROJECT = {"common", "rewards", "data_gen", "models", "inference", "training", "sft_warmup", "grpo", "evaluation",
           "pipeline"}
MODEL_LIBRARIES = {"torch", "transformers", "trl", "peft", "accelerate"}
# package -> what it must never import (anywhere in its modules, also inside functions)
FORBIDDEN = {
    "rewards": (PROJECT - {"rewards"}) | MODEL_LIBRARIES,  # a pure leaf
    "common": (PROJECT - {"common", "rewards"}) | {"transformers", "trl", "peft", "accelerate"},
    "data_gen": {"models", "inference", "training", "sft_warmup", "grpo", "evaluation", "pipeline"} | MODEL_LIBRARIES,
    "models": {"inference", "training", "sft_warmup", "grpo", "evaluation", "pipeline"},
    "inference": {"training", "sft_warmup", "grpo", "evaluation", "pipeline"},
    "evaluation": {"training", "sft_warmup", "grpo", "pipeline", "trl"},  # evaluation knows no trainer
    "training": {"sft_warmup", "grpo", "evaluation", "pipeline"},
    "sft_warmup": {"grpo", "evaluation", "pipeline"},  # SFT and GRPO meet only through saved checkpoints
    "grpo": {"sft_warmup", "evaluation", "pipeline"},
}


def imported_top_level_names(package: str) -> dict[str, set[str]]:
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package).glob("*.py")):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
        found[path.name] = names
    return found


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_package_imports_only_what_its_layer_may(package):
    for module, names in imported_top_level_names(package).items():
        assert not names & FORBIDDEN[package], f"{package}/{module} imports {sorted(names & FORBIDDEN[package])}"


def test_shared_constants_are_declared_once():
    declarations = {}
    for path in ROOT.glob("*/*.py"):
        if path.parts[-2] not in PROJECT:
            continue
        for node in ast.parse(path.read_text()).body:
            targets = node.targets if isinstance(node, ast.Assign) else []
            for target in targets:
                if isinstance(target, ast.Name) and isinstance(node.value, ast.Tuple):
                    declarations.setdefault(target.id, []).append(str(path.relative_to(ROOT)))
    assert declarations["DOMAINS"] == ["rewards/scoring.py"]
    for name in ("MODALITIES", "TINY_FAMILIES", "TINY_SIZES"):
        assert declarations[name] == ["common/constants.py"], name
    assert "FAMILIES" not in declarations and "SIZES" not in declarations


def test_files_are_replaced_in_one_place():
    """Atomic writes go through common.files (a temporary sibling, then os.replace); no other module renames."""
    offenders = []
    for path in ROOT.glob("*/*.py"):
        if path.parts[-2] not in PROJECT | {"bench"} or path.name == "files.py":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Attribute) and node.attr in ("replace", "rename") and isinstance(
                    node.value, ast.Name) and node.value.id == "os":
                offenders.append(str(path.relative_to(ROOT)))
            if isinstance(node, ast.Attribute) and node.attr == "rename":
                offenders.append(str(path.relative_to(ROOT)))  # a folder staged and renamed by hand
    assert offenders == []
