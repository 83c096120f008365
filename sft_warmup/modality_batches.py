"""Batches of one modality each, the two modalities' batches spread evenly through training (`modality_batches`).

In a shuffled batch of a mixed warm-up every text trajectory is padded to the length of the image ones. Batches
grouped by length (transformers' sampler) avoid the padding but run about ten batches of one modality in a row,
and the chess image warm-up then stops learning to track image moves (README). Here each batch is of one modality
and the batches take turns in proportion to the modalities' shares (one to one at image_fraction 0.5); each
modality is reshuffled once its examples are used up, its last incomplete batch left for the next round.
`text_first_batches` puts that many text batches ahead of the turns: the board is written the same after a text
move as after an image one, and a text step costs about half an image step.

The order is fixed by the seed and laid out for the whole run, read by a sequential sampler, so a resumed run
reads the batches it had not reached yet. Under DDP each process reads every world_size-th batch, so that one
optimizer step holds batches of both modalities.
"""

from __future__ import annotations

import random
from collections.abc import Sequence

import datasets

from sft_warmup.dataset import image_counts


def _batches(indices: list[int], batch_size: int, rng: random.Random):
    """Whole batches of `indices`, forever: each round a new shuffle, its incomplete last batch dropped."""
    while True:
        order = indices[:]
        rng.shuffle(order)
        for start in range(0, len(order) - batch_size + 1, batch_size):
            yield order[start:start + batch_size]


def batch_order(is_image: Sequence[bool], batch_size: int, batches: int, seed: int, text_first: int = 0) -> list[int]:
    """Example indices for `batches` batches of `batch_size`, each batch all image or all text examples: the first
    `text_first` batches text, then image batches at evenly spread positions in the share of image examples."""
    images = [i for i, flag in enumerate(is_image) if flag]
    texts = [i for i, flag in enumerate(is_image) if not flag]
    for name, group in (("image", images), ("text", texts)):
        if len(group) < batch_size:
            raise ValueError(f"modality_batches needs at least one batch ({batch_size}) of {name} examples, "
                             f"got {len(group)}")
    if batches < 1:
        raise ValueError(f"modality_batches lays out a fixed number of steps: set max_steps (got {batches} batches)")
    if not 0 <= text_first < batches:
        raise ValueError(f"text_first_batches must be at least 0 and under the run's {batches} batches, "
                         f"got {text_first}")
    rng = random.Random(seed)
    streams = {True: _batches(images, batch_size, rng), False: _batches(texts, batch_size, rng)}
    total = len(is_image)
    order = []
    for _ in range(text_first):
        order.extend(next(streams[False]))
    for k in range(batches - text_first):
        image_slot = (k + 1) * len(images) // total > k * len(images) // total
        order.extend(next(streams[image_slot]))
    return order


def by_modality(dataset: datasets.Dataset, batch_size: int, batches: int, seed: int,
                text_first: int = 0) -> datasets.Dataset:
    """`dataset` in `batch_order`, one row per example read, for a sequential sampler."""
    counts = image_counts(dataset)
    return dataset.select(batch_order([count > 0 for count in counts], batch_size, batches, seed, text_first))
