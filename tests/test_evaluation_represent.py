"""`python -m evaluation represent` on the tiny Gemma 3: the files, their shapes, and bad input."""

import json

import numpy as np
import pytest

from evaluation.cli import main

FILES = ("representations.json", "vectors.npz", "cka_by_layer.png", "probe_transfer.png")


def _argv(model, data, out, *extra, domain="shell", limit=8):
    return ["represent", "--model", str(model), "--data", str(data), "--domain", domain, "--limit", str(limit),
            "--num-actions", "4", "--output", str(out), "--batch-size", "4", "--no-progress", *extra]


@pytest.mark.parametrize("domain", ["shell", "chess"])
def test_represent_writes_every_output(tiny_gemma3_dir, shell_dataset_dir, chess_dataset_dir, tmp_path, domain):
    data = shell_dataset_dir if domain == "shell" else chess_dataset_dir
    out = tmp_path / "rep"
    assert main(_argv(tiny_gemma3_dir, data, out, domain=domain)) == 0
    for name in FILES:
        assert (out / name).is_file()
    document = json.loads((out / "representations.json").read_text())
    layers = document["layers"]
    assert document["count"] == 8 and document["domain"] == domain and document["pooling"] == "action_mean"
    assert [r["layer"] for r in layers] == list(range(len(layers))) and len(layers) == 3  # embeddings + 2 blocks
    keys = {"layer", "cka", "cka_shuffled", "mean_cosine", "probe_text_to_image", "probe_image_to_text",
            "probe_same_modality"}
    assert all(keys <= set(r) and keys - {"layer"} <= set(r["last_token"]) for r in layers)
    assert sorted(p.name for p in out.glob("pca_layer_*.png")) == ["pca_layer_0.png", "pca_layer_1.png",
                                                                    "pca_layer_2.png"]
    vectors = np.load(out / "vectors.npz")
    for layer in range(3):
        assert vectors[f"text_{layer}"].shape == vectors[f"image_{layer}"].shape == (8, 128)
        assert vectors[f"text_last_{layer}"].shape == (8, 128)
    assert list(vectors["example_ids"]) == document["example_ids"]
    # the stored vectors are the ones the records were computed from
    from inference.representations import linear_cka

    assert linear_cka(vectors["text_2"], vectors["image_2"]) == pytest.approx(layers[2]["cka"], rel=1e-6)


def test_represent_refuses_a_folder_with_outputs_and_overwrites_on_request(tiny_gemma3_dir, shell_dataset_dir,
                                                                          tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--pca-layers", "1")) == 0
    assert [p.name for p in out.glob("pca_layer_*.png")] == ["pca_layer_1.png"]
    before = (out / "representations.json").read_text()
    capsys.readouterr()
    assert main(_argv(tiny_gemma3_dir, shell_dataset_dir, out)) == 2
    assert "already holds representations.json" in capsys.readouterr().err
    assert (out / "representations.json").read_text() == before
    assert main(_argv(tiny_gemma3_dir, shell_dataset_dir, out, "--overwrite", "--seed", "1")) == 0
    assert json.loads((out / "representations.json").read_text())["seed"] == 1


@pytest.mark.parametrize("extra, message", [
    (["--limit", "3"], "--limit must be at least 4"),
    (["--pca-layers", "7"], "--pca-layers 7 is not a layer"),
    (["--num-actions", "0"], "--num-actions must be at least 1"),
])
def test_represent_bad_input_is_one_line_and_writes_nothing(tiny_gemma3_dir, shell_dataset_dir, tmp_path, capsys,
                                                             extra, message):
    out = tmp_path / "rep"
    assert main(_argv(tiny_gemma3_dir, shell_dataset_dir, out) + extra) == 2
    errors = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and message in errors[0]
    assert not (out / "representations.json").exists()


def test_represent_needs_enough_rows_and_a_model(tmp_path, shell_dataset_dir, tiny_gemma3_dir, capsys):
    assert main(_argv(tiny_gemma3_dir, shell_dataset_dir, tmp_path / "a", limit=50)) == 2
    assert "fewer than the 50" in capsys.readouterr().err
    assert main(_argv(tmp_path / "no-model", shell_dataset_dir, tmp_path / "b")) == 2
    assert "cannot load model" in capsys.readouterr().err
