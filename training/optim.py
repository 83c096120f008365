"""The optimizers the training stages build, where the stock ones fall short.

transformers' Adafactor creates its factored second-moment state (a row and a column vector per matrix) as plain
tensors. Under FSDP2 the parameters and gradients are DTensors, so its first step fails with
`aten.add_.Tensor got mixed torch.Tensor and DTensor`. `Adafactor` below is the same optimizer with that state
created as DTensors, placed where the reductions that update it put their results: the row vector sharded as
the matrix's rows are, the column vector replicated. Every other line of the update is transformers' own, and
DTensor carries out the cross-shard means and norms, so a sharded step equals an unsharded one.
"""

from __future__ import annotations

import torch
from transformers.optimization import Adafactor as _TransformersAdafactor


def _replicate_partials(tensor):
    from torch.distributed.tensor import Replicate

    placements = [Replicate() if placement.is_partial() else placement for placement in tensor.placements]
    return tensor.redistribute(tensor.device_mesh, placements)


class Adafactor(_TransformersAdafactor):
    """transformers.optimization.Adafactor that also steps DTensor (FSDP2-sharded) parameters."""

    @torch.no_grad()
    def step(self, closure=None):
        from torch.distributed.tensor import DTensor

        for group in self.param_groups:
            for p in group["params"]:
                if p.grad is None or not isinstance(p.grad, DTensor) or len(self.state[p]) > 0:
                    continue
                factored, use_first_moment = self._get_options(group, p.grad.shape)
                if not factored:
                    continue  # the parent's torch.zeros_like(grad) is already a DTensor
                grad = p.grad.float() if p.grad.dtype in (torch.float16, torch.bfloat16) else p.grad
                zeros = torch.zeros_like(grad)
                state = self.state[p]
                state["step"] = 0
                if use_first_moment:
                    state["exp_avg"] = zeros.clone()
                state["exp_avg_sq_row"] = _replicate_partials(zeros.sum(dim=-1))
                state["exp_avg_sq_col"] = _replicate_partials(zeros.sum(dim=-2))
                state["RMS"] = 0
        return super().step(closure)


def optimizer_cls_and_kwargs(training_args, model=None):
    """(optimizer class, kwargs) as the Trainer would build them from `training_args`, with the DTensor-aware
    Adafactor in place of transformers' own; for the Trainer's `optimizer_cls_and_kwargs`."""
    from transformers import Trainer

    optimizer_cls, kwargs = Trainer.get_optimizer_cls_and_kwargs(training_args, model)
    if optimizer_cls is _TransformersAdafactor:
        optimizer_cls = Adafactor
    return optimizer_cls, kwargs
