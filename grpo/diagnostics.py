"""GRPO diagnostics beyond what TRL logs itself.

TRL 1.16 already logs, per logging step: `rewards/<name>/mean|std`, `reward`, `reward_std`,
`frac_reward_zero_std` (groups with no reward spread, hence no learning signal), `completions/mean_length`
and friends, `kl`, `entropy` and `clip_ratio/*`. This module adds the valid-answer rate (`valid_answer_rate`,
through the `log_metric` hook TRL hands to reward functions) and a few sample completions per generation
appended to `samples.jsonl` in the output folder.
"""

from __future__ import annotations

import functools
import json
import os

from rewards.text import completion_text


def is_valid_answer(domain: str, text: str) -> bool:
    from rewards.parsing import parse_chess_answer, parse_shell_answer

    parse = parse_chess_answer if domain == "chess" else parse_shell_answer
    return parse(text) is not None


def with_diagnostics(reward_func, domain: str, samples_path: str | None, num_samples: int, is_main: bool):
    """Wrap one reward function so that each call also logs the valid-answer rate and saves samples.

    The wrapper keeps the reward's name (TRL names the `rewards/<name>/...` metrics after `__name__`) and
    returns its values unchanged.
    """

    @functools.wraps(reward_func)
    def wrapped(completions, **kwargs):
        values = reward_func(completions, **kwargs)
        texts = [completion_text(c) for c in completions]
        valid = [is_valid_answer(domain, t) for t in texts]
        log_metric = kwargs.get("log_metric")
        if log_metric is not None and valid:
            log_metric("valid_answer_rate", sum(valid) / len(valid))
        if is_main and samples_path and num_samples > 0:
            state = kwargs.get("trainer_state")
            step = state.global_step if state is not None else None
            targets = kwargs.get("final_state") or [None] * len(texts)
            ids = kwargs.get("example_id") or [None] * len(texts)
            os.makedirs(os.path.dirname(samples_path) or ".", exist_ok=True)
            with open(samples_path, "a") as handle:
                for i in range(min(num_samples, len(texts))):
                    handle.write(json.dumps({
                        "step": step, "example_id": ids[i], "target": targets[i], "completion": texts[i],
                        "reward": values[i], "valid": valid[i],
                    }) + "\n")
        return values

    return wrapped
