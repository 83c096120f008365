"""TRL's GRPOTrainer with two cross-modal additions, each at one of its extension points.

- Cross-modal alignment (`alignment_coef > 0`): for every completion sampled from the text prompt of a trajectory,
  the KL divergence, over the completion tokens, from the policy on that text prompt to the policy on the image
  prompt of the same trajectory, given the same completion prefix. The text side is the teacher (no gradient), so
  the term pulls image-prompt behaviour toward text-prompt behaviour and leaves the text policy to the GRPO loss.
  `_generate_and_score_completions` attaches each row's image prompt; `_compute_loss` adds
  `alignment_coef * KL`. With `alignment_coef == 0` nothing is attached or computed: the loss is GRPO's own.
- Modality-grouped batches (`batch_groups`): when each trajectory is shown entirely as text or entirely as images
  (per-trajectory mixing), every generation batch is drawn from one group, since a processor batch cannot hold
  prompts with and without images. `_get_train_sampler` returns `GroupedRepeatSampler` for that.
"""

from __future__ import annotations

import torch
from trl import GRPOTrainer
from trl.trainer.utils import RepeatSampler

ALIGNMENT_ESTIMATORS = ("full", "sampled")
ALIGNMENT_PROMPT = "alignment_prompt"  # dataset columns holding each row's paired image prompt
ALIGNMENT_IMAGES = "alignment_images"


class GroupedRepeatSampler(RepeatSampler):
    """RepeatSampler whose every batch of `batch_size` distinct prompts comes from a single group.

    The order is random (seeded, the same in every process): each group is shuffled and cut into batches (an
    incomplete last batch is dropped, as RepeatSampler drops one), then the batches of all groups are shuffled
    together, so the groups alternate in proportion to their sizes.
    """

    def __init__(self, data_source, groups: list, **kwargs):
        super().__init__(data_source, **kwargs)
        if len(groups) != self.num_samples:
            raise ValueError(f"{len(groups)} group labels for {self.num_samples} rows")
        self.groups = list(groups)

    def _batches(self) -> list[list[int]]:
        order = torch.randperm(self.num_samples, generator=self.generator).tolist() if self.shuffle \
            else list(range(self.num_samples))
        batches = []
        for group in dict.fromkeys(self.groups):
            members = [i for i in order if self.groups[i] == group]
            batches += [members[s:s + self.batch_size] for s in range(0, len(members) - self.batch_size + 1,
                                                                      self.batch_size)]
        if self.shuffle:
            batches = [batches[i] for i in torch.randperm(len(batches), generator=self.generator).tolist()]
        return batches

    def __iter__(self):
        for chunk in self._batches():
            for _ in range(self.repeat_count):
                for index in chunk:
                    for _ in range(self.mini_repeat_count):
                        yield index

    def __len__(self) -> int:
        sizes = {group: self.groups.count(group) for group in set(self.groups)}
        batches = sum(size // self.batch_size for size in sizes.values())
        return batches * self.batch_size * self.mini_repeat_count * self.repeat_count


class CrossModalGRPOTrainer(GRPOTrainer):
    """GRPOTrainer plus the cross-modal alignment term and modality-grouped batches (see the module docstring)."""

    def __init__(self, *args, alignment_coef: float = 0.0, alignment_estimator: str = "full",
                 batch_groups: list | None = None, **kwargs):
        if alignment_coef < 0:
            raise ValueError(f"alignment_coef must be >= 0, got {alignment_coef}")
        if alignment_estimator not in ALIGNMENT_ESTIMATORS:
            raise ValueError(f"alignment_estimator must be one of {', '.join(ALIGNMENT_ESTIMATORS)}")
        self.alignment_coef = float(alignment_coef)
        self.alignment_estimator = alignment_estimator
        self.batch_groups = batch_groups
        super().__init__(*args, **kwargs)
        if self.alignment_coef and not {ALIGNMENT_PROMPT, ALIGNMENT_IMAGES} <= set(self.train_dataset[0]):
            raise ValueError(f"alignment_coef > 0 needs the columns {ALIGNMENT_PROMPT} and {ALIGNMENT_IMAGES}")

    # -- batches ------------------------------------------------------------------------------------------------
    def _get_train_sampler(self, dataset=None):
        if self.batch_groups is None:
            return super()._get_train_sampler(dataset)
        return GroupedRepeatSampler(
            dataset if dataset is not None else self.train_dataset,
            groups=self.batch_groups,
            mini_repeat_count=self.num_generations,
            batch_size=self.args.generation_batch_size // self.num_generations,
            repeat_count=self.num_iterations * self.args.steps_per_generation,
            shuffle=self.shuffle_dataset,
            seed=self.args.seed,
        )

    # -- alignment ----------------------------------------------------------------------------------------------
    def _generate_and_score_completions(self, inputs):
        output = super()._generate_and_score_completions(inputs)
        if self.alignment_coef:
            # One entry per row, so TRL's shuffling and splitting of the batch carry it along with the row.
            output[ALIGNMENT_PROMPT] = [{"prompt": x[ALIGNMENT_PROMPT], "images": x[ALIGNMENT_IMAGES]} for x in inputs]
        return output

    def _compute_loss(self, model, inputs):
        loss = super()._compute_loss(model, inputs)
        if not self.alignment_coef:
            return loss
        term = self.alignment_term(model, inputs)
        mode = "train" if self.model.training else "eval"
        self._metrics[mode]["alignment/kl"].append(self.accelerator.gather(term.detach()).mean().item())
        normalizer = self.current_gradient_accumulation_steps if mode == "train" else 1.0
        return loss + self.alignment_coef * term / normalizer

    def _paired_image_inputs(self, prompts: list[dict], device) -> dict:
        """The image prompts of the batch's rows, tokenized left-padded like TRL's prompt_ids."""
        processor = self.processing_class
        tokenizer = getattr(processor, "tokenizer", processor)
        texts = [processor.apply_chat_template(p["prompt"], add_generation_prompt=True, tokenize=False)
                 for p in prompts]
        side = tokenizer.padding_side
        tokenizer.padding_side = "left"
        try:
            encoded = processor(text=texts, images=[list(p["images"]) for p in prompts], padding=True,
                                return_tensors="pt")
        finally:
            tokenizer.padding_side = side
        encoded = {key: value.to(device) for key, value in encoded.items()}
        if "pixel_values" in encoded and encoded["pixel_values"].is_floating_point():
            encoded["pixel_values"] = encoded["pixel_values"].to(self.model.dtype)
        return encoded

    def _completion_logits(self, model, prompt_ids, prompt_mask, completion_ids, completion_mask, extra=None):
        """Logits (temperature-scaled) predicting each completion token, after `prompt_ids` and the earlier ones."""
        extra = dict(extra or {})
        input_ids = torch.cat([prompt_ids, completion_ids], dim=1)
        attention_mask = torch.cat([prompt_mask, completion_mask], dim=1)
        for key in ("token_type_ids", "mm_token_type_ids"):  # per-token fields: the completion holds no image
            if key in extra:
                extra[key] = torch.cat([extra[key], torch.zeros_like(completion_ids)], dim=1)
        size = completion_ids.size(1)
        logits = model(input_ids=input_ids, attention_mask=attention_mask, logits_to_keep=size + 1, **extra).logits
        return logits[:, :-1].float() / self.temperature

    def alignment_term(self, model, inputs) -> torch.Tensor:
        """Mean over completion tokens of KL(policy | text prompt || policy | image prompt), the text side detached.

        "full" sums the KL over the vocabulary at each token. "sampled" is the k3 estimator on the sampled tokens
        alone (exp(r) - r - 1 with r = log p_image - log p_text), whose gradient has the same expectation under
        the text policy that drew the completions; it goes through TRL's fused log-probabilities and never holds
        vocabulary-sized logits (the choice for real vocabularies of ~260k tokens).
        """
        completion_ids, completion_mask = inputs["completion_ids"], inputs["completion_mask"]
        mask = completion_mask if "tool_mask" not in inputs else completion_mask * inputs["tool_mask"]
        paired = inputs[ALIGNMENT_PROMPT]
        image = self._paired_image_inputs(paired, completion_ids.device)
        image_ids, image_mask = image.pop("input_ids"), image.pop("attention_mask")
        if self.alignment_estimator == "full":
            with torch.no_grad():
                teacher = self._completion_logits(model, inputs["prompt_ids"], inputs["prompt_mask"], completion_ids,
                                                  completion_mask)
            student = self._completion_logits(model, image_ids, image_mask, completion_ids, completion_mask, image)
            teacher_logp = torch.log_softmax(teacher, dim=-1)
            per_token = (teacher_logp.exp() * (teacher_logp - torch.log_softmax(student, dim=-1))).sum(-1)
        else:
            size = completion_ids.size(1)
            with torch.no_grad():
                teacher, _, _ = self._get_per_token_logps_and_entropies(
                    model, torch.cat([inputs["prompt_ids"], completion_ids], dim=1),
                    torch.cat([inputs["prompt_mask"], completion_mask], dim=1), size)
            for key in ("token_type_ids", "mm_token_type_ids"):
                if key in image:
                    image[key] = torch.cat([image[key], torch.zeros_like(completion_ids)], dim=1)
            student, _, _ = self._get_per_token_logps_and_entropies(
                model, torch.cat([image_ids, completion_ids], dim=1), torch.cat([image_mask, completion_mask], dim=1),
                size, num_images=[len(p["images"]) for p in paired], **image)
            ratio = student - teacher
            per_token = torch.exp(ratio) - ratio - 1
        return (per_token * mask).sum() / mask.sum().clamp(min=1.0)
