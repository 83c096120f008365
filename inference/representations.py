"""Where the text and image representations of the same trajectories part: pooled hidden states per layer,
linear CKA, and linear probes trained in one modality and tested in the other.

Each trajectory goes through the model twice, as its text prompt and as its image prompt (the benchmark's
chain-of-thought prompts, `data_gen.prompts.build_prompt`), with `output_hidden_states=True`. Every layer's states
(layer 0 is the embedding output, with the image features merged in; layer k the output of decoder block k) are
pooled two ways:

- `action_mean`: the mean over the action span, the tokens after "Here are the moves played:" and before the
  final question. Text prompts hold the action lines there; image prompts the image tokens and their captions.
- `last_token`: the last prompt token (the end of the generation prompt), where the first answer token is predicted.

Per layer and pooling: linear CKA between the text and the image matrices (rows paired by trajectory), the same with
the image rows shuffled (the chance level of that number), the cosine between the two modalities' mean vectors, and
ridge-classifier probes of the entity state (see `state_labels`) cross-fitted over folds of trajectories: trained on
one modality's training folds and tested on the held-out folds of the same modality and of the other.

Model-side code that knows no trainer and no benchmark runner: the `python -m evaluation represent` command and the
GRPO callback both call `represent`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

MOVES_MARKER = "Here are the moves played:"  # chat templates may trim the newline after it
POOLINGS = ("action_mean", "last_token")
CHESS_SQUARE_CLASSES = ".PNBRQKpnbrqk"  # empty, then python-chess's piece symbols
RIDGE_ALPHAS = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0)  # times the mean eigenvalue of the standardised features
DEFAULT_FOLDS = 5
SHUFFLES = 10  # permutations averaged for the chance level of CKA


# -- CKA ----------------------------------------------------------------------------------------------------------
def _centered(x) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 2:
        raise ValueError(f"expected a 2-D matrix (rows = examples), got shape {x.shape}")
    return x - x.mean(axis=0, keepdims=True)


def _centered_gram(x: np.ndarray) -> np.ndarray:
    return x @ x.T  # x is column-centred, so this is already H (x x^T) H


def linear_cka(x, y) -> float:
    """Linear CKA (Kornblith et al., 2019) between two representations of the same n examples (rows paired).

    ||Y^T X||_F^2 / (||X^T X||_F ||Y^T Y||_F) on column-centred matrices, computed through the n x n Gram matrices
    when there are fewer rows than columns. 0.0 when either matrix is constant.
    """
    x, y = _centered(x), _centered(y)
    if x.shape[0] != y.shape[0]:
        raise ValueError(f"CKA needs paired rows: {x.shape[0]} vs {y.shape[0]}")
    if x.shape[0] < 2:
        raise ValueError("CKA needs at least two examples")
    if x.shape[0] < max(x.shape[1], y.shape[1]):
        kx, ky = _centered_gram(x), _centered_gram(y)
        cross, norm_x, norm_y = np.sum(kx * ky), np.linalg.norm(kx), np.linalg.norm(ky)
    else:
        cross = np.linalg.norm(y.T @ x) ** 2
        norm_x, norm_y = np.linalg.norm(x.T @ x), np.linalg.norm(y.T @ y)
    if norm_x == 0 or norm_y == 0:
        return 0.0
    return float(cross / (norm_x * norm_y))


def shuffled_cka(x, y, *, seed: int = 0, shuffles: int = SHUFFLES) -> float:
    """Mean linear CKA with the rows of `y` permuted at random: what CKA gives when the pairing carries nothing."""
    x, y = _centered(x), _centered(y)
    rng = np.random.default_rng(seed)
    kx = _centered_gram(x)
    ky = _centered_gram(y)
    norm = np.linalg.norm(kx) * np.linalg.norm(ky)
    if norm == 0:
        return 0.0
    values = []
    for _ in range(shuffles):
        order = rng.permutation(len(y))
        values.append(np.sum(kx * ky[np.ix_(order, order)]) / norm)
    return float(np.mean(values))


def mean_cosine(x, y) -> float:
    """Cosine between the mean vector of `x` and the mean vector of `y` (uncentred: where each modality sits)."""
    a = np.asarray(x, dtype=np.float64).mean(axis=0)
    b = np.asarray(y, dtype=np.float64).mean(axis=0)
    denominator = np.linalg.norm(a) * np.linalg.norm(b)
    return float(a @ b / denominator) if denominator else 0.0


# -- probes -------------------------------------------------------------------------------------------------------
@dataclass
class StateLabels:
    """What the probes predict: `labels[i, s]` is the class of slot s of trajectory i, scored where `mask[i, s]`."""

    labels: np.ndarray  # (n, slots) int
    mask: np.ndarray  # (n, slots) bool
    classes: int
    description: str
    markers: list = field(default_factory=list)  # one categorical value per trajectory, for the PCA plots


def state_labels(domain: str, rows: list[dict]) -> StateLabels:
    """The entity state after the trajectory, as probe targets.

    shell: one slot, the final ball position (3 classes), every trajectory scored.
    chess: 64 slots, the contents of each square of the final board (13 classes: empty or one of the 12 pieces),
    scored only on the squares whose contents differ between the initial and the final board (the benchmark's
    changed squares), so that a probe cannot score by copying the starting position.
    """
    if domain == "shell":
        from rewards.scoring import shell_target

        finals = [shell_target(row["final_state"]) for row in rows]
        if any(value not in (1, 2, 3) for value in finals):
            raise ValueError("a shell row has a final_state outside 1-3")
        labels = np.array([[value - 1] for value in finals], dtype=np.int64)
        return StateLabels(labels, np.ones_like(labels, dtype=bool), 3,
                           "final ball position (3 classes), every trajectory", markers=finals)
    if domain == "chess":
        from rewards.fen import fen_squares

        labels, mask, markers = [], [], []
        for row in rows:
            final, initial = fen_squares(row["final_state"]), fen_squares(row["initial_state"])
            if final is None or initial is None:
                raise ValueError(f"row {row.get('example_id')!r} has a FEN python-chess rejects")
            labels.append([CHESS_SQUARE_CLASSES.index(square) for square in final])
            mask.append([a != b for a, b in zip(initial, final)])
            markers.append(_last_moved_piece(row, final))
        return StateLabels(np.array(labels, dtype=np.int64), np.array(mask, dtype=bool), len(CHESS_SQUARE_CLASSES),
                           "final contents of the changed squares (13 classes per square: empty or a piece), "
                           "scored on the squares that differ between the initial and the final board",
                           markers=markers)
    raise ValueError(f"unknown domain {domain!r}; expected chess or shell")


def _last_moved_piece(row: dict, final_squares: str) -> str:
    """The piece type standing on the last move's destination square (the PCA plots' marker for chess)."""
    import chess

    if not row["actions"]:
        return "none"
    square = chess.parse_square(str(row["actions"][-1])[2:4])
    index = (7 - chess.square_rank(square)) * 8 + chess.square_file(square)  # FEN order: a8 .. h1
    return final_squares[index].upper() if final_squares[index] != "." else "none"


def _one_hot(labels: np.ndarray, classes: int) -> np.ndarray:
    """(n, slots) class ids -> (n, slots * classes) indicators, slot after slot."""
    n, slots = labels.shape
    out = np.zeros((n, slots, classes))
    np.put_along_axis(out, labels[:, :, None], 1.0, axis=2)
    return out.reshape(n, slots * classes)


def _slot_argmax(scores: np.ndarray, slots: int, classes: int) -> np.ndarray:
    return scores.reshape(len(scores), slots, classes).argmax(axis=2)


def _masked_accuracy(predicted: np.ndarray, labels: np.ndarray, mask: np.ndarray) -> tuple[int, int]:
    return int(((predicted == labels) & mask).sum()), int(mask.sum())


class RidgeProbe:
    """A ridge classifier (least squares on one-hot targets, an L2 penalty) over standardised features, with the
    penalty chosen by leave-one-out accuracy on the training rows alone (closed form through one SVD)."""

    def __init__(self, classes: int, alphas=RIDGE_ALPHAS):
        self.classes, self.alphas = classes, alphas

    def fit(self, x: np.ndarray, labels: np.ndarray, mask: np.ndarray) -> RidgeProbe:
        x = np.asarray(x, dtype=np.float64)
        self.mean, self.std = x.mean(axis=0), x.std(axis=0)
        self.std[self.std == 0] = 1.0
        z = (x - self.mean) / self.std
        y = _one_hot(labels, self.classes)
        self.y_mean = y.mean(axis=0)
        y = y - self.y_mean
        slots = labels.shape[1]
        u, s, vt = np.linalg.svd(z, full_matrices=False)
        scale = float(np.mean(s**2)) if len(s) else 0.0
        scale = scale or 1.0  # constant features: every penalty predicts the training mean
        uty = u.T @ y
        best = None
        for alpha in self.alphas:
            shrink = s**2 / (s**2 + alpha * scale)
            fitted = u @ (shrink[:, None] * uty)
            leverage = (u**2) @ shrink
            loo = (fitted - leverage[:, None] * y) / np.clip(1 - leverage, 1e-9, None)[:, None]
            correct, total = _masked_accuracy(_slot_argmax(loo + self.y_mean, slots, self.classes), labels, mask)
            score = correct / total if total else 0.0
            if best is None or score >= best[0]:  # ties go to the stronger penalty
                best = (score, alpha, shrink)
        _, self.alpha, shrink = best
        self.weights = vt.T @ ((shrink / np.where(s > 0, s, 1.0))[:, None] * uty)
        self.slots = slots
        return self

    def predict(self, x: np.ndarray) -> np.ndarray:
        z = (np.asarray(x, dtype=np.float64) - self.mean) / self.std
        return _slot_argmax(z @ self.weights + self.y_mean, self.slots, self.classes)


def fold_ids(n: int, folds: int = DEFAULT_FOLDS, seed: int = 0) -> np.ndarray:
    """Which of `folds` cross-fitting folds each of n trajectories falls in (seeded, sizes within one)."""
    if n < 4:
        raise ValueError(f"the probes need at least 4 trajectories, got {n}")
    folds = max(2, min(folds, n // 2))
    order = np.random.default_rng(seed).permutation(n)
    ids = np.empty(n, dtype=np.int64)
    ids[order] = np.arange(n) % folds
    return ids


def probe_transfer(text: np.ndarray, image: np.ndarray, state: StateLabels, *, folds: int = DEFAULT_FOLDS,
                   seed: int = 0) -> dict:
    """Probe accuracies over held-out trajectories: each fold's probe is trained on the other folds of one
    modality and tested on this fold in both modalities, so every transfer number is measured on trajectories
    the probe never saw. Also `probe_chance`: predicting each slot's most frequent class."""
    n = len(text)
    if len(image) != n or len(state.labels) != n:
        raise ValueError(f"paired rows needed: {n} text, {len(image)} image, {len(state.labels)} labels")
    ids = fold_ids(n, folds, seed)
    counts = {key: [0, 0] for key in ("text_to_text", "text_to_image", "image_to_image", "image_to_text")}
    for fold in np.unique(ids):
        train, test = ids != fold, ids == fold
        labels, mask = state.labels[test], state.mask[test]
        for source, target, matrix, other in (("text", "image", text, image), ("image", "text", image, text)):
            probe = RidgeProbe(state.classes).fit(matrix[train], state.labels[train], state.mask[train])
            for name, features in ((f"{source}_to_{source}", matrix), (f"{source}_to_{target}", other)):
                correct, total = _masked_accuracy(probe.predict(features[test]), labels, mask)
                counts[name][0] += correct
                counts[name][1] += total
    # Chance: each slot's most frequent class over all rows (a per-fold majority would be anti-correlated with
    # its own test fold, and fall below chance).
    majority = np.array([np.bincount(column[scored], minlength=state.classes).argmax() if scored.any() else 0
                         for column, scored in zip(state.labels.T, state.mask.T)])
    counts["chance"] = list(_masked_accuracy(np.broadcast_to(majority, state.labels.shape), state.labels, state.mask))
    rate = {key: (c / t if t else None) for key, (c, t) in counts.items()}
    same = [rate["text_to_text"], rate["image_to_image"]]
    return {
        "probe_text_to_image": rate["text_to_image"],
        "probe_image_to_text": rate["image_to_text"],
        "probe_same_modality": None if None in same else (same[0] + same[1]) / 2,
        "probe_text_to_text": rate["text_to_text"],
        "probe_image_to_image": rate["image_to_image"],
        "probe_chance": rate["chance"],
    }


def compare_layer(text: np.ndarray, image: np.ndarray, state: StateLabels, *, seed: int = 0,
                  folds: int = DEFAULT_FOLDS) -> dict:
    """Every per-layer figure for one pooling: cka, cka_shuffled, mean_cosine and the probe accuracies."""
    return {
        "cka": linear_cka(text, image),
        "cka_shuffled": shuffled_cka(text, image, seed=seed),
        "mean_cosine": mean_cosine(text, image),
        **probe_transfer(text, image, state, folds=folds, seed=seed),
    }


# -- hidden states ------------------------------------------------------------------------------------------------
def _question_of(prompt: dict) -> str:
    """The final question of a benchmark prompt: the last line of its user turn."""
    content = prompt["prompt"][-1]["content"]
    last = content if isinstance(content, str) else next(p["text"] for p in reversed(content) if p["type"] == "text")
    return last.rsplit("\n", 1)[-1]


def action_char_span(templated: str, question: str) -> tuple[int, int]:
    """Characters of `templated` (a chat-templated benchmark prompt) between the moves marker and the final
    question: the action lines of a text prompt, the images and their captions in an image prompt."""
    head = templated.find(MOVES_MARKER)
    tail = templated.rfind(question)
    if head < 0 or tail < 0 or tail < head + len(MOVES_MARKER):
        raise ValueError("the prompt has no action list between 'Here are the moves played:' and its final question")
    return head + len(MOVES_MARKER), tail


def action_token_span(offsets, start_char: int, end_char: int, shift: int) -> tuple[int, int]:
    """[first, last) positions among a prompt's tokens whose characters lie in [start_char, end_char + shift).

    `offsets` are the (start, end) characters of each real token in the processor's text, in which image
    placeholders have been expanded; every expansion lies inside the action span, so the span's end moves by the
    `shift` of the expansion and its start stays.
    """
    end = end_char + shift
    inside = [i for i, (a, b) in enumerate(offsets) if b > a and a >= start_char and b <= end]
    if not inside:
        raise ValueError("no token falls inside the action span")
    return inside[0], inside[-1] + 1


def _tokenizer(processor):
    return getattr(processor, "tokenizer", processor)


@dataclass
class PooledStates:
    """`action_mean[layer]` and `last_token[layer]`: (n, hidden) float32 matrices, rows in prompt order."""

    action_mean: np.ndarray  # (layers, n, hidden)
    last_token: np.ndarray  # (layers, n, hidden)
    spans: list[tuple[int, int]]  # [first, last) of each action span, counted in the prompt's unpadded tokens

    @property
    def span_lengths(self) -> list[int]:
        return [last - first for first, last in self.spans]


def pooled_hidden_states(model, processor, prompts: list[dict], *, batch_size: int = 16,
                         progress: bool = False, desc: str = "hidden states") -> PooledStates:
    """Hidden states of every layer for `prompts` ({"prompt", "images"}), pooled per prompt (no generation)."""
    import torch
    from tqdm.auto import tqdm

    if batch_size < 1:
        raise ValueError("batch_size must be at least 1")
    if not prompts:
        raise ValueError("no prompts to encode")
    tokenizer = _tokenizer(processor)
    if not getattr(tokenizer, "is_fast", False):
        raise ValueError("the action span is located through token offsets, which need a fast tokenizer")
    means, lasts, spans = [], [], []
    was_training = model.training
    model.eval()
    bar = tqdm(total=len(prompts), desc=desc, unit="ex", disable=not progress)
    try:
        with torch.no_grad():
            for start in range(0, len(prompts), batch_size):
                batch = prompts[start:start + batch_size]
                texts = [processor.apply_chat_template(p["prompt"], add_generation_prompt=True, tokenize=False)
                         for p in batch]
                plain_ends = [max(b for _, b in offsets) for offsets in
                              tokenizer(texts, add_special_tokens=False, return_offsets_mapping=True)["offset_mapping"]]
                kwargs = {"text": texts, "padding": True, "return_tensors": "pt", "return_offsets_mapping": True}
                if any(p.get("images") for p in batch):
                    if not all(p.get("images") for p in batch):
                        raise ValueError("a batch mixes prompts with and without images")
                    kwargs["images"] = [list(p["images"]) for p in batch]
                inputs = processor(**kwargs)
                offsets = inputs.pop("offset_mapping")
                inputs = inputs.to(model.device)
                if "pixel_values" in inputs and inputs["pixel_values"].is_floating_point():
                    inputs["pixel_values"] = inputs["pixel_values"].to(model.dtype)
                hidden = model(**inputs, output_hidden_states=True, return_dict=True).hidden_states
                hidden = torch.stack([h.float() for h in hidden])  # (layers, batch, tokens, hidden)
                for row, (prompt, text) in enumerate(zip(batch, texts)):
                    real = inputs["attention_mask"][row].nonzero().flatten().cpu()
                    row_offsets = offsets[row][real].tolist()
                    shift = max(b for _, b in row_offsets) - plain_ends[row]
                    first, last = action_token_span(row_offsets, *action_char_span(text, _question_of(prompt)),
                                                    shift)
                    positions = real[first:last].to(hidden.device)
                    means.append(hidden[:, row, positions].mean(dim=1).cpu().numpy())
                    lasts.append(hidden[:, row, real[-1]].cpu().numpy())
                    spans.append((first, last))
                bar.update(len(batch))
    finally:
        bar.close()
        if was_training:
            model.train()
    return PooledStates(np.stack(means, axis=1), np.stack(lasts, axis=1), spans)


# -- the analysis -------------------------------------------------------------------------------------------------
@dataclass
class Representations:
    """The pooled matrices of both modalities, the probe targets and the per-layer records."""

    domain: str
    example_ids: list[str]
    text: PooledStates
    image: PooledStates
    state: StateLabels
    records: list[dict]

    @property
    def layers(self) -> int:
        return self.text.action_mean.shape[0]


def paired_prompts(rows: list[dict], domain: str, style: str | None = None) -> tuple[list[dict], list[dict]]:
    """The text prompt and the image prompt of each (truncated) row; rows without `image_actions` are drawn."""
    from data_gen.prompts import DEFAULT_STYLE, build_prompt

    style = style or DEFAULT_STYLE
    text = [build_prompt(row, domain, style=style, modality="text") for row in rows]
    image = [build_prompt(row, domain, style=style, modality="image") for row in rows]
    return text, image


def analyse(text: PooledStates, image: PooledStates, state: StateLabels, *, seed: int = 0,
            folds: int = DEFAULT_FOLDS) -> list[dict]:
    """One record per layer: the `action_mean` figures at the top level, the `last_token` ones under that key."""
    records = []
    for layer in range(text.action_mean.shape[0]):
        record = {"layer": layer,
                  **compare_layer(text.action_mean[layer], image.action_mean[layer], state, seed=seed, folds=folds)}
        record["last_token"] = compare_layer(text.last_token[layer], image.last_token[layer], state, seed=seed,
                                             folds=folds)
        records.append(record)
    return records


def represent(model, processor, rows: list[dict], domain: str, *, batch_size: int = 16, seed: int = 0,
              folds: int = DEFAULT_FOLDS, progress: bool = False, style: str | None = None) -> Representations:
    """The whole analysis for truncated benchmark rows (each needs at least one action)."""
    if len(rows) < 4:
        raise ValueError(f"the analysis needs at least 4 trajectories, got {len(rows)}")
    if any(not row["actions"] for row in rows):
        raise ValueError("every trajectory needs at least one action (the action span would be empty)")
    state = state_labels(domain, rows)
    text_prompts, image_prompts = paired_prompts(rows, domain, style)
    text = pooled_hidden_states(model, processor, text_prompts, batch_size=batch_size, progress=progress,
                                desc="text hidden states")
    image = pooled_hidden_states(model, processor, image_prompts, batch_size=batch_size, progress=progress,
                                 desc="image hidden states")
    records = analyse(text, image, state, seed=seed, folds=folds)
    return Representations(domain, [str(row["example_id"]) for row in rows], text, image, state, records)
