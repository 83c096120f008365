"""GRPO prompt datasets: MET-Bench rows turned into TRL conversational prompts with an `images` column.

The selection (which trajectories, truncated to `num_actions`) is made once on the cheap text-only view of
the split; prompts and images are built when a row is read, so 10,000 ten-image trajectories never sit in
memory at once.
"""

from __future__ import annotations

import datasets

from grpo.config import ConfigError


def needs_images(modality: str) -> bool:
    return modality in ("image", "mixed")


def _load(script_args, split: str, images: bool) -> datasets.Dataset:
    from data_gen.loader import load_split

    try:
        return load_split(script_args.domain, script_args.dataset_path, split=split, images=images,
                          image_size=script_args.image_size)
    except (FileNotFoundError, KeyError, ValueError, OSError) as error:
        where = script_args.dataset_path or "the official dataset"
        raise ConfigError("dataset_path", f"cannot load split {split!r} of {where}: {error}") from error


def _check_images(source: datasets.Dataset, script_args, field_name: str, modality: str) -> None:
    row = source[0] if len(source) else {}
    if not row.get("image_actions"):
        where = script_args.dataset_path or "the official dataset"
        raise ConfigError(field_name, f"modality {modality!r} needs action images, which {where} lacks")


class PromptSource:
    """Selected rows of one split; `prompt_for(i, modality, image_fraction)` builds the i-th prompt."""

    def __init__(self, script_args, split: str, limit: int, with_images: bool, limit_field: str,
                 strict_limit: bool = True, keep=None, style: str | None = None):
        from data_gen.schema import select_prefixes

        self.domain = script_args.domain
        self.num_actions = script_args.num_actions
        self.style = style or script_args.prompt_style
        text_view = _load(script_args, split, images=False)
        try:
            candidates = select_prefixes(list(text_view), script_args.num_actions, None)
        except ValueError as error:
            raise ConfigError("num_actions", f"split {split!r}: {error}") from error
        selected = [row for row in candidates if keep is None or keep(row)][:limit]
        if strict_limit and len(selected) < limit:
            raise ConfigError(limit_field, f"split {split!r} has only {len(selected)} usable trajectories of "
                                           f"{script_args.num_actions} actions, {limit} asked for")
        index_of = {row["example_id"]: i for i, row in enumerate(text_view)}
        self.rows = selected
        self.source_indices = [index_of[row["example_id"]] for row in selected]
        self.image_view = _load(script_args, split, images=True) if with_images else None

    def __len__(self) -> int:
        return len(self.rows)

    def row(self, i: int, with_images: bool) -> dict:
        from data_gen.schema import truncate_row

        if not with_images:
            return self.rows[i]
        return truncate_row(self.image_view[self.source_indices[i]], self.num_actions)

    def prompt_for(self, i: int, modality: str, image_fraction: float | None = None) -> dict:
        from data_gen.prompts import build_prompt

        row = self.row(i, needs_images(modality))
        return build_prompt(row, self.domain, style=self.style, modality=modality, image_fraction=image_fraction)


def _per_trajectory(script_args) -> bool:
    return script_args.modality == "mixed" and getattr(script_args, "mix_per", "action") == "trajectory"


def build_train_dataset(script_args) -> tuple[datasets.Dataset, PromptSource]:
    """Training prompts: columns prompt, images (image/mixed only), final_state, initial_state, example_id; with
    alignment_coef > 0 also alignment_prompt and alignment_images, the image prompt of the same trajectory."""
    from data_gen.mixing import row_modality

    aligned = getattr(script_args, "alignment_coef", 0.0) > 0
    mix_per = getattr(script_args, "mix_per", "action")
    with_images = needs_images(script_args.modality) or aligned
    keep = None
    if script_args.modality == "mixed" and not _per_trajectory(script_args):
        from data_gen.prompts import image_mask

        # A mixed prompt that drew no image at all cannot share a generation batch with image prompts
        # (the processor needs images for every prompt of a batch that has any): such rows are left out.
        def keep(row):
            return any(image_mask(row["example_id"], script_args.num_actions, "mixed", script_args.image_fraction))

    source = PromptSource(script_args, "train", script_args.num_train_trajectories, with_images,
                          "num_train_trajectories", keep=keep)
    if with_images:
        _check_images(source.image_view, script_args, "alignment_coef" if aligned and script_args.modality == "text"
                      else "modality", "image" if aligned else script_args.modality)
    table = datasets.Dataset.from_dict({
        "row": list(range(len(source))),
        "example_id": [row["example_id"] for row in source.rows],
        "final_state": [row["final_state"] for row in source.rows],
        "initial_state": [row["initial_state"] for row in source.rows],
    })

    def to_prompts(batch: dict) -> dict:
        built = [source.prompt_for(i, *row_modality(example_id, script_args.modality, script_args.image_fraction,
                                                    mix_per))
                 for i, example_id in zip(batch["row"], batch["example_id"])]
        out = {
            "prompt": [item["prompt"] for item in built],
            "example_id": batch["example_id"],
            "final_state": batch["final_state"],
            "initial_state": batch["initial_state"],
        }
        if needs_images(script_args.modality):
            out["images"] = [item["images"] for item in built]
        if aligned:
            paired = [source.prompt_for(i, "image") for i in batch["row"]]
            out["alignment_prompt"] = [item["prompt"] for item in paired]
            out["alignment_images"] = [item["images"] for item in paired]
        return out

    return table.with_transform(to_prompts), source


def batch_groups(script_args, source: PromptSource) -> list[str] | None:
    """Per training row, the modality its prompt is shown in, when generation batches must not mix the two
    (per-trajectory mixing); None otherwise."""
    if not _per_trajectory(script_args):
        return None
    from data_gen.mixing import row_modality

    groups = [row_modality(row["example_id"], "mixed", script_args.image_fraction, "trajectory")[0]
              for row in source.rows]
    return groups


def build_eval_source(script_args) -> PromptSource:
    """The fixed validation subset decoded by the cross-modal callback (first examples in order), always with
    the benchmark's chain-of-thought prompt, whatever prompt_style training uses."""
    from data_gen.prompts import DEFAULT_STYLE

    with_images = any(needs_images(m) for m in script_args.eval_modalities) or getattr(
        script_args, "cross_modal_representations", False)
    source = PromptSource(script_args, "validation", script_args.eval_num_examples, with_images,
                          "eval_num_examples", strict_limit=False, style=DEFAULT_STYLE)
    if with_images:
        _check_images(source.image_view, script_args, "eval_modalities", "image")
    return source
