"""Will the optimizer's updates survive being written into the weights?

An update is added to a weight and rounded to the weight's dtype. bfloat16 keeps 8 significant bits, so an update
smaller than half the spacing between neighbouring bfloat16 values at that weight (|w| / 256 up to a factor of 2)
rounds back to the same weight, every step again: the rounding does not accumulate. Adam-style optimizers and
Adafactor (as the Trainer builds it: no relative step, no parameter scaling) move each weight by about the learning
rate, so at the paper's 1e-7..5e-7 only weights smaller than about 256 x lr (~1e-4) move at all: under 1% of a
model whose weights have a spread of 0.02.

The fix is fp32 master weights: load the model in float32 and keep `bf16: true`, which computes the forward and
backward passes in bfloat16 (autocast) while the optimizer steps the float32 copy. `check_updates_survive` is the
start-up check that says so before a run spends hours not learning.
"""

from __future__ import annotations

import logging

import torch

from training.args import ConfigError

logger = logging.getLogger(__name__)

# Significant bits of each low-precision float type (the stored mantissa plus the implicit one).
SIGNIFICANT_BITS = {torch.bfloat16: 8, torch.float16: 11}
# Below this share of moving weights a run is refused; below WARN_BELOW it is allowed with a warning.
REFUSE_BELOW = 0.5
WARN_BELOW = 0.9
_SAMPLE = 1 << 16  # elements looked at per tensor: enough for the share to 0.5%, cheap on a 4B model


class VanishingUpdatesError(ConfigError):
    """The configured learning rate is below the trainable weights' precision (reported against `dtype`)."""

    def __init__(self, message: str):
        super().__init__("dtype", message)


def _local(tensor: torch.Tensor) -> torch.Tensor:
    """The elements this process holds (a DTensor's shard, a ZeRO-3 partition), flattened."""
    local = tensor.to_local() if hasattr(tensor, "to_local") else getattr(tensor, "ds_tensor", tensor)
    return local.detach().reshape(-1)


def moving_share(weights: torch.Tensor, step: float) -> float:
    """Share of `weights` that an update of size `step` changes once rounded back to their dtype (1.0 for dtypes
    outside SIGNIFICANT_BITS, where float32's 24 bits keep any update of a useful size)."""
    bits = SIGNIFICANT_BITS.get(weights.dtype)
    if bits is None or weights.numel() == 0:
        return 1.0
    # |w| = m * 2**e with m in [0.5, 1): neighbouring values are 2**(e - bits) apart, so an update moves w when
    # it exceeds half of that (zero and subnormal weights always move).
    _, exponent = torch.frexp(weights.float())
    half_spacing = torch.ldexp(torch.ones_like(weights, dtype=torch.float32), exponent - bits - 1)
    return ((half_spacing < step) | (weights == 0)).float().mean().item()


def trainable_moving_share(model, learning_rate: float) -> tuple[float, torch.dtype] | None:
    """(share of trainable low-precision weights that move at `learning_rate`, their dtype), from up to
    65,536 evenly spaced elements per tensor; None when no trainable weight is in bfloat16 or float16."""
    moved = total = 0.0
    dtype = None
    for parameter in model.parameters():
        if not parameter.requires_grad or parameter.dtype not in SIGNIFICANT_BITS:
            continue
        flat = _local(parameter)
        if flat.numel() == 0:
            continue
        if flat.numel() > _SAMPLE:
            flat = flat[:: flat.numel() // _SAMPLE]
        moved += moving_share(flat, learning_rate) * flat.numel()
        total += flat.numel()
        dtype = parameter.dtype
    return None if total == 0 else (moved / total, dtype)


def check_updates_survive(model, learning_rate: float) -> float | None:
    """Refuse (VanishingUpdatesError, naming the fix) a run whose updates would mostly round away; warn when a
    noticeable share would. Returns the share of trainable weights that move, or None when all are float32."""
    found = trainable_moving_share(model, learning_rate)
    if found is None:
        return None
    share, dtype = found
    name = str(dtype).removeprefix("torch.")
    what = (f"learning_rate {learning_rate:g} is below {name}'s resolution for {1 - share:.1%} of the trainable "
            f"weights, which would never change")
    fix = (f"load the weights in float32 (dtype: float32) and keep bf16: true, which computes in bfloat16 while "
           f"the optimizer steps float32 master weights, or train LoRA adapters (use_peft: true)")
    if share < REFUSE_BELOW:
        raise VanishingUpdatesError(f"{what}: {fix}")
    if share < WARN_BELOW:
        logger.warning("%s; to train all of them, %s", what, fix)
    return share
