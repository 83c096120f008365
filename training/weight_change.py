"""A run that does not learn, at a glance: how much of the trainable weights each optimizer step changed.

Logged with each training log (console, `trainer_state.json`'s log_history, TensorBoard), averaged over the
optimizer steps since the last one:
- `weights/changed_fraction`: share of the stepped weights (trainable, with a gradient) whose stored value changed
  in a step. Near 0 means the updates round away (bfloat16 weights at a tiny learning rate) or the gradient is
  zero; near 1 is normal.
- `weights/update_ratio`: RMS of the step's change over RMS of the weights (about lr / |w| for Adafactor and
  Adam; 1e-7..5e-7 / 0.02 = 5e-6..2.5e-5 at the paper's rates).

Both are measured on up to `sample` evenly spaced elements of each trainable tensor (a copy of the whole model
would double its memory), on each process's own shard under FSDP or ZeRO-3, and summed over the processes.
"""

from __future__ import annotations

import torch
from transformers import TrainerCallback

PREFIX = "weights/"


def _local_flat(parameter: torch.Tensor) -> torch.Tensor:
    local = parameter.to_local() if hasattr(parameter, "to_local") else getattr(parameter, "ds_tensor", parameter)
    return local.detach().reshape(-1)


class WeightChangeCallback(TrainerCallback):
    """Snapshot sampled trainable weights when an optimizer step begins, compare when it ends. Call `bind(trainer)`
    once the trainer exists: the figures join the trainer's own averaged metrics (TRL's `_metrics`)."""

    def __init__(self, sample: int = 4096):
        self.sample = sample
        self.trainer = None
        self._before: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []
        self._stepped: set[int] | None = None

    def bind(self, trainer) -> WeightChangeCallback:
        if not hasattr(trainer, "_metrics"):
            raise TypeError(f"{type(trainer).__name__} keeps no TRL metrics to log the weight change with")
        self.trainer = trainer
        return self

    def _sampled(self):
        for parameter in self.trainer.model.parameters():
            if not parameter.requires_grad:
                continue
            flat = _local_flat(parameter)
            if flat.numel() == 0:
                continue
            if flat.numel() > self.sample:
                index = torch.linspace(0, flat.numel() - 1, self.sample, device=flat.device).long()
            else:
                index = torch.arange(flat.numel(), device=flat.device)
            yield parameter, index, flat[index]

    def on_step_begin(self, args, state, control, **kwargs):
        # Parameters change only at the optimizer step (inside the engine's backward under DeepSpeed), so the
        # start and the end of a step bracket exactly one update.
        self._before = [(parameter, index, values.clone()) for parameter, index, values in self._sampled()]
        self._stepped = None

    def on_pre_optimizer_step(self, args, state, control, **kwargs):
        # Weights without a gradient (the vision tower in a text run) are not stepped: leave them out, so that a
        # normal step reads near 1. DeepSpeed keeps gradients to itself: there every trainable weight counts.
        stepped = {id(parameter) for parameter, _, _ in self._before if parameter.grad is not None}
        self._stepped = stepped or None

    def figures(self) -> dict[str, float]:
        """Change since the last on_step_begin: {"weights/changed_fraction": ..., "weights/update_ratio": ...}."""
        device = self.trainer.accelerator.device
        totals = torch.zeros(4, dtype=torch.float64, device=device)  # changed, counted, sum of d^2, sum of w^2
        for parameter, index, before in self._before:
            if self._stepped is not None and id(parameter) not in self._stepped:
                continue
            after = _local_flat(parameter)[index]
            delta = after.double() - before.double()
            totals[0] += (after != before).sum().to(device)
            totals[1] += index.numel()
            totals[2] += delta.pow(2).sum().to(device)
            totals[3] += before.double().pow(2).sum().to(device)
        if self.trainer.accelerator.num_processes > 1:
            totals = self.trainer.accelerator.reduce(totals, reduction="sum")
        changed, counted, update_sq, weight_sq = totals.tolist()
        if counted == 0:
            return {}
        ratio = (update_sq / weight_sq) ** 0.5 if weight_sq > 0 else 0.0
        return {f"{PREFIX}changed_fraction": changed / counted, f"{PREFIX}update_ratio": ratio}

    def on_step_end(self, args, state, control, **kwargs):
        if not self._before:
            return
        for name, value in self.figures().items():
            self.trainer._metrics["train"][name].append(value)
        self._before = []
