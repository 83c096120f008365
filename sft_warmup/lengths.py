"""Token lengths of SFT examples, for the trainer's length-grouped sampling (`train_sampling_strategy`).

TRL does not tokenize vision datasets ahead of the collator, so transformers' LengthGroupedSampler has no
`input_ids` to measure: it reads a length column instead. A length here is the chat-templated text's token count
plus the tokens each image expands to. In a mixed warm-up, grouping by it puts text trajectories with text ones and
image trajectories with image ones, instead of padding every text trajectory in a batch to image length (which
changes what the warm-up learns, not only its speed: README).
"""

from __future__ import annotations

import datasets

from sft_warmup.dataset import image_counts

LENGTH_SAMPLERS = ("group_by_length", "batch_rebalance")


def _text(processor, example: dict) -> str:
    return processor.apply_chat_template(example["prompt"] + example["completion"], tokenize=False)


def tokens_per_image(processor, example: dict) -> int:
    """How many tokens one image of `example` becomes: the processor's expansion of the templated text with its
    images, less the same text tokenized without them, per image."""
    text = _text(processor, example)
    expanded = processor(text=[text], images=[example["images"]], return_tensors=None)["input_ids"][0]
    plain = processor.tokenizer(text)["input_ids"]
    return max(0, (len(expanded) - len(plain)) // len(example["images"]))


def with_lengths(dataset: datasets.Dataset, processor, column: str = "length") -> datasets.Dataset:
    """`dataset` with `column` holding each example's estimated token count (images at the size of the first
    example that has any; every example of a recipe draws its images at one size)."""
    if column in dataset.column_names:
        raise ValueError(f"the SFT dataset already has a {column!r} column")
    counts_of_images = image_counts(dataset)
    first = next((i for i, count in enumerate(counts_of_images) if count), None)
    per_image = tokens_per_image(processor, dataset[first]) if first is not None else 0
    texts = [_text(processor, {"prompt": p, "completion": c})
             for p, c in zip(dataset["prompt"], dataset["completion"])]
    counts = processor.tokenizer(texts)["input_ids"]
    return dataset.add_column(column, [len(ids) + per_image * n for ids, n in zip(counts, counts_of_images)])
