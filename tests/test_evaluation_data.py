"""Where a run's examples come from: the official data when --data is absent, and only the images it shows."""

import hashlib
import json

import datasets
import PIL.Image
import pytest
from transformers import AutoModelForImageTextToText, AutoProcessor

import data_gen.loader
import data_gen.render
from data_gen.generate import generate_dataset
from data_gen.loader import load_split
from data_gen.schema import select_prefixes, truncate_row
from evaluation import backends
from evaluation.backends import HFBackend
from evaluation.cli import main
from evaluation.responses import read_records
from evaluation.runner import RunData

NUM_ACTIONS = 12  # more actions than the settings use, as the official rows (100 actions) have


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    """Shell folders with lazy and with embedded images, and a copy of the embedded one in the hub layout."""
    root = tmp_path_factory.mktemp("eval-data")
    built = {}
    for mode in ("lazy", "embed"):
        built[mode] = root / mode
        generate_dataset("shell", built[mode], train=6, validation=2, test=6, num_actions=NUM_ACTIONS, seed=3,
                         images=mode, image_size=64, num_proc=1)
    hub = root / "MET-Bench-Shell"
    (hub / "full").mkdir(parents=True)
    lines = ["---", "configs:", "- config_name: full", "  data_files:"]
    for split, ds in datasets.load_from_disk(str(built["embed"])).items():
        ds.to_parquet(str(hub / "full" / f"{split}-00000-of-00001.parquet"))
        lines += [f"  - split: {split}", f"    path: full/{split}-*.parquet"]
    (hub / "README.md").write_text("\n".join(lines + ["---", ""]))
    built["hub"] = hub
    return built


@pytest.fixture
def counters(monkeypatch):
    """Counts images rendered by the loader's transform, rendered here, and decoded from stored bytes."""
    counts = {"loader_renders": 0, "renders": 0, "decodes": 0}

    def counting(name, function):
        def wrapper(*args, **kwargs):
            counts[name] += 1
            return function(*args, **kwargs)
        return wrapper

    monkeypatch.setattr(data_gen.loader, "render_action", counting("loader_renders", data_gen.loader.render_action))
    monkeypatch.setattr(data_gen.render, "render_action", counting("renders", data_gen.render.render_action))
    monkeypatch.setattr(PIL.Image, "open", counting("decodes", PIL.Image.open))
    return counts


@pytest.fixture
def hub_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(tmp_path / "cache"))


@pytest.mark.parametrize("mode", ["lazy", "embed", "hub"])
def test_only_the_images_of_the_kept_actions_are_produced(folders, mode, counters, hub_cache):
    path = str(folders[mode])
    full = load_split("shell", path, split="test")[2]["image_actions"]
    counters.update(loader_renders=0, renders=0, decodes=0)
    data = RunData({"data": [path]})
    row = truncate_row(load_split("shell", path, split="test", images=False)[2], 3)

    images = data.with_images(row, "shell", "test")["image_actions"]

    assert [image.tobytes() for image in images] == [image.tobytes() for image in full[:3]]
    assert images[0].size == (64, 64)
    produced = {"lazy": {"loader_renders": 0, "renders": 3, "decodes": 0}}.get(
        mode, {"loader_renders": 0, "renders": 0, "decodes": 3})
    assert counters == produced


@pytest.fixture(scope="module")
def tiny_backend(tiny_gemma3_dir):
    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    return HFBackend(model, AutoProcessor.from_pretrained(tiny_gemma3_dir), batch_size=2)


def _run_official(out, *flags):
    return main(["run", "--model", "tiny-gemma3", "--output", str(out), "--domains", "shell", "--max-new-tokens", "2",
                 "--batch-size", "2", "--no-progress", *flags])


def test_without_data_the_official_split_and_selection_rule_are_used(
        tmp_path, folders, tiny_backend, counters, hub_cache, monkeypatch):
    real_load_split = data_gen.loader.load_split
    paths = []

    def official_from_the_local_copy(domain, path=None, **kwargs):
        paths.append(path)  # the hub is out of reach here: its copy stands in for path=None
        return real_load_split(domain, str(folders["hub"]) if path is None else path, **kwargs)

    monkeypatch.setattr(data_gen.loader, "load_split", official_from_the_local_copy)
    monkeypatch.setattr(backends, "build_backend", lambda config: tiny_backend)
    out = tmp_path / "run"
    assert _run_official(out, "--modalities", "text", "image", "--num-actions", "10", "--limit", "3") == 0

    assert paths and set(paths) == {None}
    source = real_load_split("shell", str(folders["hub"]), images=False)
    expected = select_prefixes(source, 10, 3)
    selection = json.loads((out / "selection.json").read_text())["settings"]
    assert set(selection) == {"shell-text", "shell-image"} and selection["shell-text"] == selection["shell-image"]
    assert [m["example_id"] for m in selection["shell-text"]] == [row["example_id"] for row in expected]
    for record in selection["shell-text"]:  # the source row holds the example; the fingerprint is of its prefix
        raw = source[record["source_row"]]
        assert raw["example_id"] == record["example_id"]
        text = json.dumps([raw["initial_state"], raw["actions"][:10]])
        assert record["fingerprint"] == hashlib.sha256(text.encode()).hexdigest()
    records, _ = read_records(out / "responses" / "shell-image.jsonl")
    assert [r["num_images"] for r in records] == [10, 10, 10]
    assert counters["decodes"] == 3 * 10 and counters["loader_renders"] == 0
    assert "official MET-Bench" in (out / "report.md").read_text()


def test_without_data_offline_is_one_error_line(tmp_path, tiny_backend, monkeypatch, capsys):
    import huggingface_hub.constants

    for module in (datasets.config, huggingface_hub.constants):  # offline, with empty caches
        monkeypatch.setattr(module, "HF_HUB_OFFLINE", True)
        monkeypatch.setattr(module, "HF_HUB_CACHE", str(tmp_path / "hub"), raising=False)
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(tmp_path / "datasets"))
    monkeypatch.setattr(backends, "build_backend", lambda config: tiny_backend)
    out = tmp_path / "run"
    assert _run_official(out, "--modalities", "text", "--limit", "2") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: cannot load the shell test split")
    assert "vanyacohen/MET-Bench-Shell" in err[0] and "HF_HUB_OFFLINE" in err[0]
    assert not out.exists()
