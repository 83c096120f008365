"""A toy-size SFT stage config for the benches that train a few steps of a pipeline-written one (bench/sft_steps.py)."""

import sys

import pytest
import yaml

TINY_SHELL_TEXT = "configs/sft_shell_text_tiny.yaml"


def write_stage(folder, model, dataset, **settings) -> str:
    """The tiny shell text SFT config on `model` and `dataset` (8 demonstrations of 2 actions, batches of 2, no stop
    check), with `settings` over it, written to `folder`/sft.yaml; returns its path."""
    stage = yaml.safe_load(open(TINY_SHELL_TEXT))
    stage.update(model_name_or_path=str(model), dataset_path=str(dataset), num_actions=2, num_demonstrations=8,
                 per_device_train_batch_size=2, image_size=112, stop_at_accuracy=None, seed=0)
    stage.update(settings)
    path = folder / "sft.yaml"
    path.write_text(yaml.safe_dump(stage))
    return str(path)


def run_bench(bench, monkeypatch, *args) -> int:
    """The exit status of `bench.main()` (a bench module) run with `args` on its command line."""
    monkeypatch.setattr(sys, "argv", [bench.__name__.rsplit(".", 1)[-1] + ".py", *args])
    return bench.main()


def one_round(bench, monkeypatch, capsys, stage_config: str, steps: int) -> str:
    """What `bench` prints after one round of `steps` steps of `stage_config` at one thread; the run must succeed."""
    assert run_bench(bench, monkeypatch, "--stage-config", stage_config, "--steps", str(steps), "--rounds", "1",
                     "--num-threads", "1") == 0
    return capsys.readouterr().out


def assert_refuses_a_missing_stage(bench, monkeypatch, stage_config: str) -> None:
    """`bench` given a stage config that is not there stops with one `error:` line that says what to run first."""
    with pytest.raises(SystemExit, match=r"^error: .* not found: run the recipe's pipeline first"):
        run_bench(bench, monkeypatch, "--stage-config", stage_config)
