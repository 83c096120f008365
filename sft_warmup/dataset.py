"""The SFT warm-up dataset: benchmark chain-of-thought prompts paired with checked demonstrations.

Rows are in TRL's conversational prompt-completion format (`prompt`, `completion`, `images`), so SFTTrainer takes
the loss on the completion (the assistant turn) only. Only the training split may be used.
"""

from __future__ import annotations

import hashlib
from typing import Iterable

import datasets
import pyarrow.compute

from data_gen.mixing import row_modality
from data_gen.prompts import DEFAULT_STYLE, build_prompt, image_mask
from data_gen.schema import select_prefixes, truncate_row
from sft_warmup.demonstrations import DEFAULT_DEMO_STYLE, make_demonstration

TRAIN_SPLIT = "train"
_CHUNK = 64  # rows built per Arrow chunk, so 1,000 ten-image examples never sit in memory as PIL images


def _conversation_features() -> dict:
    """The columns every SFT example has: the prompt, its completion, its images and its id."""
    part = {"type": datasets.Value("string"), "text": datasets.Value("string")}
    return {
        "prompt": datasets.List({"role": datasets.Value("string"), "content": datasets.List(part)}),
        "completion": datasets.List({"role": datasets.Value("string"), "content": datasets.Value("string")}),
        "images": datasets.List(datasets.Image()),
        "example_id": datasets.Value("string"),
    }


def sft_features(domain: str) -> datasets.Features:
    state = datasets.Value("string") if domain == "chess" else datasets.Value("int64")
    return datasets.Features({
        **_conversation_features(),
        "initial_state": state,
        "final_state": state,
    })


def sft_example(row: dict, domain: str, demo_style: str = DEFAULT_DEMO_STYLE, modality: str = "text",
                image_fraction: float | None = None, *, mix_per: str = "action", answer: str | None = None) -> dict:
    """One training example from a truncated row: the evaluation's prompt and the demonstration answer (or
    `answer`, a completion obtained elsewhere, such as the model's own for the text prompt)."""
    modality, image_fraction = row_modality(str(row["example_id"]), modality, image_fraction, mix_per)
    prompt = build_prompt(row, domain, style=DEFAULT_STYLE, modality=modality, image_fraction=image_fraction)
    if answer is None:
        mask = image_mask(str(row["example_id"]), len(row["actions"]), modality, image_fraction)
        answer = make_demonstration(row, domain, demo_style, mask=mask)
    return {
        "prompt": prompt["prompt"],
        "completion": [{"role": "assistant", "content": answer}],
        "images": prompt["images"],
        "example_id": str(row["example_id"]),
        "initial_state": row["initial_state"],
        "final_state": row["final_state"],
    }


def image_counts(dataset: datasets.Dataset) -> list[int]:
    """How many images each example of an SFT dataset has, counted from the Arrow column without decoding one."""
    images = dataset.select_columns(["images"]).with_format("arrow")[:]["images"]
    return pyarrow.compute.list_value_length(images).fill_null(0).to_pylist()


class EncodedImages:
    """PNG bytes per distinct image, encoded once: action images repeat (three shell swaps, the common chess
    moves), and encoding, not drawing, is what a dataset of ten-image examples spends its time on."""

    def __init__(self):
        self._bytes: dict[tuple, bytes] = {}

    def __call__(self, images: list) -> list:
        from data_gen.render import encode_png

        encoded = []
        for image in images:
            key = (image.mode, image.size, image.tobytes())
            if key not in self._bytes:
                self._bytes[key] = encode_png(image.convert("RGB") if image.mode not in ("RGB", "L") else image)
            encoded.append({"bytes": self._bytes[key], "path": None})
        return encoded


def curriculum_length(example_id: str, min_num_actions: int, num_actions: int) -> int:
    """A demonstration's length under the length curriculum: uniform in min..max, fixed by the row's id."""
    digest = hashlib.sha256(f"length\x00{example_id}".encode()).digest()
    return min_num_actions + int.from_bytes(digest[:8], "big") % (num_actions - min_num_actions + 1)


def training_rows(rows: Iterable[dict], *, num_actions: int, num_demonstrations: int | None,
                  min_num_actions: int | None = None) -> list[dict]:
    """The rows demonstrations are made from, selected as the benchmark selects (unique truncated prefixes), each
    cut to its curriculum length when `min_num_actions` is set; `_index` is the row's position in `rows`."""
    indexed = ({**row, "_index": index} for index, row in enumerate(rows))
    selected = select_prefixes(indexed, num_actions, num_demonstrations)
    if min_num_actions is None:
        return selected
    return [truncate_row(row, curriculum_length(str(row["example_id"]), min_num_actions, num_actions))
            for row in selected]


def build_sft_examples(rows: Iterable[dict], domain: str, *, num_actions: int, num_demonstrations: int | None,
                       demo_style: str = DEFAULT_DEMO_STYLE, modality: str = "text",
                       image_fraction: float | None = None, images_for=None,
                       min_num_actions: int | None = None, mix_per: str = "action",
                       answers: dict[str, str] | None = None) -> datasets.Dataset:
    """The SFT dataset from training rows (see `training_rows`).

    `images_for(index)` returns the action images of the index-th row; without it, rows carry their own
    `image_actions` (or have them drawn). Images are fetched per chunk, after selection. With `min_num_actions`,
    each selected row is cut to its own curriculum length: short demonstrations teach the one-step update that
    long ones chain, which a small model otherwise learns slowly. With `answers` (example id -> completion), those
    completions are the targets and rows without one are left out.
    """
    selected = training_rows(rows, num_actions=num_actions, num_demonstrations=num_demonstrations,
                             min_num_actions=min_num_actions)
    if answers is not None:
        selected = [row for row in selected if answers.get(str(row["example_id"])) is not None]
    features = sft_features(domain)
    chunks, encode = [], EncodedImages()
    for start in range(0, len(selected), _CHUNK):
        examples = []
        for row in selected[start:start + _CHUNK]:
            if images_for is not None and modality != "text":
                row = {**row, "image_actions": list(images_for(row["_index"]))[:len(row["actions"])]}
            answer = answers[str(row["example_id"])] if answers is not None else None
            example = sft_example(row, domain, demo_style, modality, image_fraction, mix_per=mix_per, answer=answer)
            examples.append({**example, "images": encode(example["images"])})
        chunks.append(datasets.Dataset.from_list(examples, features=features))
    if not chunks:
        raise ValueError("no training rows to build demonstrations from")
    return datasets.concatenate_datasets(chunks) if len(chunks) > 1 else chunks[0]


def build_sft_dataset(domain: str, *, dataset_path: str | None, split: str = TRAIN_SPLIT, num_actions: int = 10,
                      num_demonstrations: int | None = 1000, demo_style: str = DEFAULT_DEMO_STYLE,
                      modality: str = "text", image_fraction: float | None = None,
                      image_size: int | None = None, min_num_actions: int | None = None, mix_per: str = "action",
                      answers: dict[str, str] | None = None) -> datasets.Dataset:
    """Load the training split (ours at `dataset_path`, or the official one when None) and build the SFT dataset."""
    if split != TRAIN_SPLIT:
        raise ValueError(f"demonstrations come from the train split only, not {split!r}")
    from data_gen.loader import load_split

    image_mask("", 0, modality, image_fraction)  # bad modality/fraction fails before any loading
    text_rows = load_split(domain, path=dataset_path, split=TRAIN_SPLIT, images=False)
    images_for = None
    if modality != "text":
        image_rows = load_split(domain, path=dataset_path, split=TRAIN_SPLIT, images=True, image_size=image_size)
        images_for = lambda index: image_rows[index]["image_actions"]  # noqa: E731
    return build_sft_examples(text_rows, domain, num_actions=num_actions, num_demonstrations=num_demonstrations,
                              demo_style=demo_style, modality=modality, image_fraction=image_fraction,
                              images_for=images_for, min_num_actions=min_num_actions, mix_per=mix_per,
                              answers=answers)


def perception_features() -> datasets.Features:
    return datasets.Features({**_conversation_features(), "action": datasets.Value("string")})


def perception_example(domain: str, action: str, image, example_id: str) -> dict:
    """The benchmark's perception question about one action image, answered with the action's text."""
    from data_gen.prompts import build_perception_prompt

    prompt = build_perception_prompt(domain, image)
    return {"prompt": prompt["prompt"], "completion": [{"role": "assistant", "content": action}],
            "images": prompt["images"], "example_id": example_id, "action": action}


def perception_actions(rows: Iterable[dict], num_actions: int, count: int | None) -> list[tuple[int, int, str]]:
    """(row index, action position, action) of the first `count` actions among each row's first `num_actions`,
    row by row: actions keep their natural frequencies (a common move is seen more often, as in tracking)."""
    chosen = []
    for index, row in enumerate(rows):
        for position, action in enumerate(row["actions"][:num_actions]):
            chosen.append((index, position, str(action)))
            if count is not None and len(chosen) >= count:
                return chosen
    return chosen


def uniform_slots(count: int, fraction: float) -> list[bool]:
    """Which of `count` examples are uniform actions: round(count * fraction) of them, spread evenly."""
    uniform = round(count * fraction)
    return [(i + 1) * uniform // count > i * uniform // count for i in range(count)]


def build_perception_dataset(domain: str, *, dataset_path: str | None, num_actions: int = 10,
                             num_demonstrations: int | None = 1000, image_size: int | None = None,
                             uniform_fraction: float = 0.0, seed: int = 0) -> datasets.Dataset:
    """Single-image perception examples (one action image -> its action text) from the training split's actions;
    with `uniform_fraction`, that share of the `num_demonstrations` are actions drawn uniformly instead
    (data_gen.uniform_actions), spread evenly among the others and drawn as the training split's images are."""
    from data_gen.loader import ActionDrawer, load_split
    from data_gen.prompts import _check_domain
    from data_gen.uniform_actions import uniform_actions

    _check_domain(domain)
    if not 0.0 <= uniform_fraction <= 1.0:
        raise ValueError(f"uniform_fraction must be in [0, 1], got {uniform_fraction}")
    if uniform_fraction and num_demonstrations is None:
        raise ValueError("uniform perception actions need a number of demonstrations")
    slots = uniform_slots(num_demonstrations, uniform_fraction) if uniform_fraction else None
    text_rows = load_split(domain, path=dataset_path, split=TRAIN_SPLIT, images=False)
    chosen = perception_actions(text_rows, num_actions, None if slots else num_demonstrations)
    if slots:
        if len(chosen) < slots.count(False):
            raise ValueError(f"the training split has {len(chosen)} actions among its first {num_actions} per row, "
                             f"fewer than the {slots.count(False)} game demonstrations asked")
        chosen = chosen[:slots.count(False)]
        drawn = iter(uniform_actions(domain, slots.count(True), seed))
        games = iter(chosen)
        chosen = [(None, i, next(drawn)) if uniform else next(games) for i, uniform in enumerate(slots)]
    if not chosen:
        raise ValueError("no training actions to build perception examples from")
    image_rows = load_split(domain, path=dataset_path, split=TRAIN_SPLIT, images=True, image_size=image_size)
    draw = ActionDrawer(domain, dataset_path, image_size) if slots else None
    features, chunks, row, row_index, encode = perception_features(), [], None, None, EncodedImages()
    for start in range(0, len(chosen), _CHUNK):
        examples = []
        for index, position, action in chosen[start:start + _CHUNK]:
            if index is None:
                example = perception_example(domain, action, draw(action), f"uniform:{seed}:{position}")
            else:
                if index != row_index:  # a row's images are drawn (or decoded) once for all its actions
                    row, row_index = image_rows[index], index
                example = perception_example(domain, action, row["image_actions"][position],
                                             f"{row['example_id']}:{position}")
            examples.append({**example, "images": encode(example["images"])})
        chunks.append(datasets.Dataset.from_list(examples, features=features))
    return datasets.concatenate_datasets(chunks) if len(chunks) > 1 else chunks[0]
