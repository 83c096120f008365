"""`python -m evaluation` end to end on the tiny Gemma 3: every setting, resume, repair, corruption, rescore."""

import json

import pytest
from transformers import AutoModelForImageTextToText, AutoProcessor

from evaluation import backends
from evaluation.backends import HFBackend
from evaluation.cli import main
from evaluation.responses import read_records

AGGREGATE_KEYS = {"accuracy", "accuracy_ci_lower", "accuracy_ci_upper", "invalid_count", "count"}
CHESS_KEYS = {"exact_match", "exact_board_match", "changed_square_accuracy", "legal_board_rate"}


class CountingBackend(HFBackend):
    """The real HF backend; counts the prompts it is asked for."""

    def __init__(self, model, processor, batch_size):
        super().__init__(model, processor, batch_size)
        self.prompts_seen = 0

    def generate(self, prompts, **kwargs):
        self.prompts_seen += len(prompts)
        return super().generate(prompts, **kwargs)


@pytest.fixture(scope="module")
def tiny_backend(tiny_gemma3_dir):
    model = AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir)
    return CountingBackend(model, AutoProcessor.from_pretrained(tiny_gemma3_dir), batch_size=2)


@pytest.fixture
def backend(tiny_backend, monkeypatch):
    tiny_backend.prompts_seen = 0
    tiny_backend.batch_size, tiny_backend.chunk_size = 2, 8
    monkeypatch.setattr(backends, "build_backend", lambda config: tiny_backend)
    return tiny_backend


def _run(out, data, *flags):
    return main(["run", "--model", "tiny-gemma3", "--output", str(out), "--data", *map(str, data),
                 "--max-new-tokens", "4", "--batch-size", "2", "--no-progress", *flags])


def _files(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_every_setting_writes_the_run_folder(tmp_path, backend, shell_dataset_dir, chess_dataset_dir):
    out = tmp_path / "run"
    code = _run(out, [shell_dataset_dir, chess_dataset_dir], "--modalities", "text", "image", "mixed", "--image-fraction", "0.5",
                "--prompt", "chain-of-thought", "cascaded", "--num-actions", "1", "2", "--limit", "2")
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    expected = {f"{d}-{m}@{n}:{s}" for d in ("chess", "shell") for n in (1, 2)
                for m, styles in (("text", ["chain-of-thought"]), ("image", ["chain-of-thought", "cascaded"]),
                                  ("mixed0.5", ["chain-of-thought", "cascaded"])) for s in styles}
    assert set(summary) == expected | {"baselines"}
    for key in expected:
        entry = summary[key]
        assert AGGREGATE_KEYS <= set(entry) and entry["count"] == 2 and entry["errors"] == 0
        if key.startswith("chess"):
            assert CHESS_KEYS <= set(entry)
        if key.endswith("cascaded"):
            assert 0.0 <= entry["perception_accuracy"] <= 1.0 and entry["perception_count"] > 0
        assert summary["baselines"][key]
    assert summary["baselines"]["shell-text@1:chain-of-thought"]["random"]["accuracy"] == pytest.approx(1 / 3)
    for key in expected:  # the tiny random model never stops within 4 tokens: every response is cut
        assert summary[key]["truncated"] == 2 and summary[key]["accuracy_pm"] is not None
    config = json.loads((out / "config.json").read_text())
    assert {(s["style"], s["max_new_tokens"]) for s in config["settings"].values()} == {
        ("chain-of-thought", 4), ("cascaded", 4)}

    selection = json.loads((out / "selection.json").read_text())["settings"]
    records, truncated = read_records(out / "responses" / "chess-image_L2_cascaded.jsonl")
    assert not truncated and [r["example_id"] for r in records] == [m["example_id"] for m in selection["chess-image@2:cascaded"]]
    record = records[0]
    assert record["finished"] and len(record["actions"]) == 2 and record["num_images"] == 0
    assert {"response", "target", "scores", "prompt", "perception", "cascaded_actions"} <= set(record)
    assert len(record["perception"]) == 2 and "<image>" not in record["prompt"]
    image_record = read_records(out / "responses" / "shell-image_L2_chain-of-thought.jsonl")[0][0]
    assert image_record["num_images"] == 2 and image_record["prompt"].count("<image>") == 2

    info = json.loads((out / "run_info.json").read_text())
    assert {"git", "packages", "dataset_fingerprint", "config"} <= set(info)
    assert info["packages"]["transformers"] and info["dataset_fingerprint"]["shell/test"]
    report = (out / "report.md").read_text()
    assert "Table 6.4 layout" in report and "Table 6.6 layout" in report and "Table 6.7 layout" in report
    assert "Game start" in report and "Random" in report
    for name in ("chess_accuracy_vs_actions", "shell_accuracy_vs_actions", "shell_accuracy_vs_image_fraction"):
        assert (out / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("style,domain", [("zero-shot", "shell"), ("few-shot", "shell"), ("fen-trace", "chess")])
def test_other_prompt_styles(tmp_path, backend, shell_dataset_dir, chess_dataset_dir, style, domain):
    out = tmp_path / style
    data = shell_dataset_dir if domain == "shell" else chess_dataset_dir
    assert _run(out, [data], "--domains", domain, "--modalities", "text", "image", "--prompt", style, "--limit", "2",
                "--num-actions", "2") == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {f"{domain}-text", f"{domain}-image", "baselines"}
    record = read_records(out / "responses" / f"{domain}-image.jsonl")[0][0]
    if style == "few-shot":
        assert record["prompt"].startswith("[10 earlier turns]")
        assert len(json.loads((out / "selection.json").read_text())["few_shot"][f"{domain}@2"]) == 5


def test_resume_after_a_crash_reuses_the_saved_batch(tmp_path, backend, shell_dataset_dir):
    out = tmp_path / "run"
    model_generate = backend.model.generate
    calls = {"n": 0}

    def crash_on_second_batch(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("simulated crash")
        return model_generate(*args, **kwargs)

    flags = ["--domains", "shell", "--modalities", "text", "--limit", "4", "--num-actions", "3"]
    backend.model.generate = crash_on_second_batch
    try:
        with pytest.raises(RuntimeError, match="simulated crash"):
            _run(out, [shell_dataset_dir], *flags)
    finally:
        del backend.model.generate
    records, _ = read_records(out / "responses" / "shell-text.jsonl")
    assert len(records) == 2 and not (out / "summary.json").exists()

    assert _run(out, [shell_dataset_dir], *flags) == 2  # the folder holds a run: --resume is required
    backend.prompts_seen = 0
    assert _run(out, [shell_dataset_dir], *flags, "--resume") == 0
    assert backend.prompts_seen == 2
    records, _ = read_records(out / "responses" / "shell-text.jsonl")
    assert sorted(r["index"] for r in records) == [0, 1, 2, 3]
    assert json.loads((out / "summary.json").read_text())["shell-text"]["count"] == 4


def test_truncated_line_is_redone_and_corruption_changes_nothing(tmp_path, backend, shell_dataset_dir, capsys):
    out = tmp_path / "run"
    flags = ["--domains", "shell", "--modalities", "text", "--limit", "4", "--num-actions", "3"]
    assert _run(out, [shell_dataset_dir], *flags) == 0
    path = out / "responses" / "shell-text.jsonl"
    complete = path.read_bytes()
    path.write_bytes(complete[:-25])  # a crash in the middle of the last write

    backend.prompts_seen = 0
    assert _run(out, [shell_dataset_dir], *flags, "--resume") == 0
    assert backend.prompts_seen == 1
    records, truncated = read_records(path)
    assert not truncated and [r["index"] for r in records] == [0, 1, 2, 3]

    lines = path.read_bytes().split(b"\n")
    lines[1] = b'{"index": 1, "exam'
    path.write_bytes(b"\n".join(lines))
    before = _files(out)
    capsys.readouterr()
    assert _run(out, [shell_dataset_dir], *flags, "--resume") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "line 2" in err[0]
    assert _files(out) == before


def test_rescore_without_the_model(tmp_path, backend, chess_dataset_dir, monkeypatch):
    out = tmp_path / "run"
    assert _run(out, [chess_dataset_dir], "--domains", "chess", "--modalities", "text", "--limit", "3",
                "--num-actions", "2") == 0
    summary = json.loads((out / "summary.json").read_text())
    path = out / "responses" / "chess-text.jsonl"
    records, _ = read_records(path)
    fen = records[0]["target"]
    records[0]["response"] = f"FINAL ANSWER: {fen}"  # as if a better parser had read this response
    path.write_text("".join(json.dumps(r) + "\n" for r in records))

    monkeypatch.setattr(backends, "build_backend", lambda config: pytest.fail("rescore must not load a model"))
    assert main(["rescore", str(out)]) == 0
    rescored = json.loads((out / "summary.json").read_text())
    assert rescored["chess-text"]["exact_match"] == pytest.approx(summary["chess-text"]["exact_match"] + 1 / 3)
    assert read_records(path)[0][0]["scores"]["exact_match"]
    (out / "report.md").unlink()
    assert main(["report", str(out)]) == 0 and (out / "report.md").exists()


@pytest.mark.parametrize("flags,message", [
    (["--limit", "0"], "--limit"),
    (["--image-fraction", "1.5", "--modalities", "mixed"], "[0, 1]"),
    (["--prompt", "fen-trace", "--domains", "shell"], "fen-trace"),
    (["--limit", "999"], "fewer than"),
    (["--modalities", "sound"], "invalid choice"),
])
def test_bad_input_is_one_error_line(tmp_path, backend, shell_dataset_dir, capsys, flags, message):
    out = tmp_path / "run"
    code = _run(out, [shell_dataset_dir], "--domains", "shell", *flags)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and err[0].startswith("error:") and message in err[0]
    assert not out.exists()
