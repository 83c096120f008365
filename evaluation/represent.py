"""`python -m evaluation represent`: where a model's text and image representations of the same trajectories part.

    python -m evaluation represent --model M --data D --domain shell --limit 200 --output-dir DIR

Writes to DIR: `representations.json` (one record per layer), `vectors.npz` (the pooled matrices, rows paired in
the records' order), `cka_by_layer.png`, `pca_layer_<k>.png` for a few layers and `probe_transfer.png`. The
analysis itself is `inference.representations`; this module selects the data, loads the model and writes the files.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from common.cli import add_output_dir
from common.files import replacing, write_json

OUTPUT_FILES = ("representations.json", "vectors.npz", "cka_by_layer.png", "probe_transfer.png")
POOLING_TEXT = {
    "action_mean": "mean over the action span (the tokens between 'Here are the moves played:' and the final "
                   "question: action lines in text prompts, image tokens and captions in image prompts)",
    "last_token": "the last prompt token (end of the generation prompt)",
}
PLOTTED_POOLING = "action_mean"


class RepresentError(Exception):
    """Bad input for the represent command, said in one line."""


def add_parser(commands) -> None:
    parser = commands.add_parser("represent", help="compare the text and image hidden states of the same trajectories")
    parser.add_argument("--model", required=True, help="local folder or hub id of a model this project loads")
    parser.add_argument("--data", nargs="+", help="data_gen folder of the domain (or a folder holding <domain>/); "
                        "default: the official MET-Bench data")
    parser.add_argument("--domain", required=True, choices=("shell", "chess"))
    parser.add_argument("--limit", type=int, default=200, help="trajectories (official selection rule)")
    add_output_dir(parser, required=True, help="folder for the outputs")
    parser.add_argument("--split", default="test")
    parser.add_argument("--num-actions", type=int, default=10, dest="num_actions")
    parser.add_argument("--batch-size", type=int, default=16)
    parser.add_argument("--dtype", default="auto")
    parser.add_argument("--seed", type=int, default=0, help="seed of the probe folds and the CKA shuffles")
    parser.add_argument("--pca-layers", nargs="+", type=int, help="layers with a PCA plot (default: first, middle, last)")
    parser.add_argument("--overwrite", action="store_true", help="replace the outputs already in --output-dir")
    parser.add_argument("--no-progress", action="store_true")


def _check(args) -> None:
    if args.limit < 4:
        raise RepresentError("--limit must be at least 4 (the probes are cross-fitted over folds of trajectories)")
    if args.num_actions < 1:
        raise RepresentError("--num-actions must be at least 1")
    if args.batch_size < 1:
        raise RepresentError("--batch-size must be at least 1")
    out = Path(args.output_dir)
    if out.exists() and not out.is_dir():
        raise RepresentError(f"--output-dir {out} is a file, not a folder")
    present = [name for name in OUTPUT_FILES if (out / name).exists()]
    if present and not args.overwrite:
        raise RepresentError(f"{out} already holds {present[0]}; pass --overwrite or choose another --output-dir")


def select_rows(args) -> list[dict]:
    """The first --limit unique prefixes of the split (the benchmark's rule), with their action images."""
    from data_gen.schema import select_prefixes
    from evaluation.runner import EvaluationError, RunData

    data = RunData({"data": args.data})
    try:
        rows = select_prefixes(data.dataset(args.domain, args.split, False), args.num_actions, args.limit)
    except EvaluationError as error:
        raise RepresentError(str(error)) from None
    except ValueError as error:
        raise RepresentError(f"{args.domain} {args.split} split: {error}") from None
    return [data.with_images(row, args.domain, args.split) for row in rows]


def _model_errors():
    from models.errors import ModelNotAvailableError

    return ModelNotAvailableError, ValueError


def layer_count(args) -> int:
    """Hidden-state layers of the model (embeddings + decoder blocks), read from its config alone."""
    from models.loading import load_config

    try:
        config = load_config(args.model)
    except _model_errors() as error:
        raise RepresentError(f"cannot load model {args.model!r}: {error}") from None
    return config.get_text_config().num_hidden_layers + 1


def load_model(args):
    from models.loading import load_model_and_processor

    try:
        return load_model_and_processor(args.model, dtype=args.dtype)
    except _model_errors() as error:
        raise RepresentError(f"cannot load model {args.model!r}: {error}") from None


def pca_layers(count: int, wanted: list[int] | None) -> list[int]:
    if wanted:
        bad = [layer for layer in wanted if not 0 <= layer < count]
        if bad:
            raise RepresentError(f"--pca-layers {bad[0]} is not a layer of this model (0..{count - 1})")
        return sorted(set(wanted))
    return sorted({0, count // 2, count - 1})


def run(args) -> dict:
    """The command: returns the content of representations.json."""
    import torch

    from inference.representations import represent

    _check(args)
    started = time.perf_counter()
    layers_for_pca = pca_layers(layer_count(args), args.pca_layers)
    rows = select_rows(args)
    model, processor = load_model(args)
    with torch.inference_mode():
        result = represent(model, processor, rows, args.domain, batch_size=args.batch_size, seed=args.seed,
                           progress=not args.no_progress)
    meta = {"model": args.model, "data": args.data, "domain": args.domain, "split": args.split,
            "num_actions": args.num_actions, "count": len(rows), "seed": args.seed}
    return write_outputs(Path(args.output_dir), result, meta, layers_for_pca, time.perf_counter() - started)


def summary_document(result, meta: dict, seconds: float | None = None) -> dict:
    document = {
        **meta,
        "pooling": PLOTTED_POOLING,
        "poolings": POOLING_TEXT,
        "layer_numbering": "0 is the embedding output (image features merged in), k the output of decoder block k",
        "probe_target": result.state.description,
        "probe": "ridge classifier on standardised vectors, penalty chosen by leave-one-out accuracy on the "
                 "training rows; 5-fold cross-fitting over trajectories, so every accuracy is on held-out "
                 "trajectories; probe_same_modality is the mean of probe_text_to_text and probe_image_to_image",
        "cka_shuffled": "mean linear CKA over 10 random pairings of the image rows (chance level)",
        "example_ids": result.example_ids,
        "layers": result.records,
    }
    if seconds is not None:
        document["seconds"] = round(seconds, 1)
    return document


def _save_npz(path: Path, result) -> None:
    arrays = {}
    for layer in range(result.layers):
        arrays[f"text_{layer}"] = result.text.action_mean[layer]
        arrays[f"image_{layer}"] = result.image.action_mean[layer]
        arrays[f"text_last_{layer}"] = result.text.last_token[layer]
        arrays[f"image_last_{layer}"] = result.image.last_token[layer]
    arrays["labels"] = result.state.labels
    arrays["label_mask"] = result.state.mask
    arrays["example_ids"] = np.array(result.example_ids)
    with replacing(path) as temporary:
        np.savez_compressed(temporary, **arrays)


def write_outputs(out: Path, result, meta: dict, layers_for_pca: list[int], seconds: float | None = None) -> dict:
    """Every output file; representations.json last, so a folder that has it is complete."""
    out.mkdir(parents=True, exist_ok=True)
    _save_npz(out / "vectors.npz", result)
    cka_plot(out / "cka_by_layer.png", result.records, meta)
    probe_plot(out / "probe_transfer.png", result.records, meta, result.state.description)
    for old in out.glob("pca_layer_*.png"):
        old.unlink()
    for layer in layers_for_pca:
        pca_plot(out / f"pca_layer_{layer}.png", result, layer, meta)
    document = summary_document(result, meta, seconds)
    write_json(out / "representations.json", document)
    return document


# -- plots --------------------------------------------------------------------------------------------------------
def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _title(meta: dict) -> str:
    return f"{meta['domain']}, {meta['count']} trajectories of {meta['num_actions']} actions"


def cka_plot(path: Path, records: list[dict], meta: dict) -> None:
    plt = _pyplot()
    layers = [r["layer"] for r in records]
    fig, ax = plt.subplots(figsize=(5.5, 3.4), dpi=150)
    ax.plot(layers, [r["cka"] for r in records], marker="o", color="C0", label="text vs image (action-span mean)")
    ax.plot(layers, [r["cka_shuffled"] for r in records], marker="o", color="C0", linestyle=":",
            label="image rows shuffled (chance)")
    ax.plot(layers, [r["last_token"]["cka"] for r in records], marker="s", color="C1", alpha=0.7,
            label="text vs image (last prompt token)")
    ax.plot(layers, [r["last_token"]["cka_shuffled"] for r in records], color="C1", linestyle=":", alpha=0.7)
    ax.set(title=f"Linear CKA, text vs image prompts\n{_title(meta)}", xlabel="layer (0 = embeddings)",
           ylabel="linear CKA", ylim=(0, 1.02))
    ax.set_xticks(layers)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def probe_plot(path: Path, records: list[dict], meta: dict, target: str) -> None:
    plt = _pyplot()
    layers = [r["layer"] for r in records]
    fig, ax = plt.subplots(figsize=(5.5, 3.6), dpi=150)
    for key, label, style in (("probe_text_to_text", "text -> text", "C0-"),
                              ("probe_text_to_image", "text -> image", "C0--"),
                              ("probe_image_to_image", "image -> image", "C1-"),
                              ("probe_image_to_text", "image -> text", "C1--"),
                              ("probe_chance", "majority class", "k:")):
        ax.plot(layers, [r[key] for r in records], style, marker="o" if key != "probe_chance" else None,
                markersize=3, label=label)
    ax.set(title=f"Linear probes of the state (action-span mean), train -> test\n{_title(meta)}",
           xlabel="layer (0 = embeddings)", ylabel="held-out accuracy", ylim=(0, 1.02))
    ax.set_xticks(layers)
    ax.grid(alpha=0.3)
    ax.legend(frameon=False, fontsize=7, ncol=2)
    fig.text(0.01, 0.005, f"target: {target.split(',')[0]}", fontsize=6, alpha=0.7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def pca_plot(path: Path, result, layer: int, meta: dict) -> None:
    """Both modalities in one 2-D projection (PCA of the stacked, jointly centred vectors)."""
    plt = _pyplot()
    text, image = result.text.action_mean[layer], result.image.action_mean[layer]
    stacked = np.concatenate([text, image]).astype(np.float64)
    stacked -= stacked.mean(axis=0)
    _, s, vt = np.linalg.svd(stacked, full_matrices=False)
    points = stacked @ vt[:2].T if len(s) >= 2 else np.zeros((len(stacked), 2))
    explained = (s[:2] ** 2 / max(np.sum(s**2), 1e-30)) if len(s) >= 2 else np.zeros(2)
    n = len(text)
    markers = [str(m) for m in result.state.markers] or ["all"] * n
    shapes = dict(zip(sorted(set(markers)), "os^DvP*Xph<>"))
    fig, ax = plt.subplots(figsize=(5, 4), dpi=150)
    for offset, modality, colour in ((0, "text", "C0"), (n, "image", "C1")):
        for value, shape in shapes.items():
            index = [i for i in range(n) if markers[i] == value]
            ax.scatter(points[offset + np.array(index, dtype=int), 0], points[offset + np.array(index, dtype=int), 1],
                       s=12, marker=shape, color=colour, alpha=0.6, linewidths=0,
                       label=f"{modality}, {value}")
    state = "final ball position" if meta["domain"] == "shell" else "piece on the last move's square"
    ax.set(title=f"Layer {layer}: action-span mean, PCA of both modalities\n{_title(meta)}",
           xlabel=f"PC 1 ({100 * explained[0]:.0f}%)", ylabel=f"PC 2 ({100 * explained[1]:.0f}%)")
    ax.legend(frameon=False, fontsize=6, title=f"modality, {state}", title_fontsize=6, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
