"""Cross-modal self-distillation targets: the model's own correct answers to the text prompts of the training
trajectories, to be learned on the image prompts of the same trajectories (`targets: self_text`).

The model reads each trajectory's actions as text, answers greedily, and the answers the domain's reward scores
1.0 become SFT targets; the prompts they are trained on show the same actions as images. Labels enter only through
that filter: the final state of the trajectory, which does not depend on the modality.
"""

from __future__ import annotations

import logging
import os

from common.cli import UsageError

logger = logging.getLogger(__name__)
RECORD_FILE = "self_distillation.jsonl"


def read_records(output_dir: str) -> list[dict]:
    """The answers recorded by an earlier start of the run in `output_dir` ([] when there are none)."""
    from common.files import read_jsonl

    path = os.path.join(output_dir, RECORD_FILE)
    if not os.path.isfile(path):
        return []
    records, _ = read_jsonl(path, lambda line: isinstance(line, dict) and "example_id" in line, "answer record")
    return records


def write_records(output_dir: str, records: list[dict]) -> None:
    from common.files import write_jsonl

    os.makedirs(output_dir, exist_ok=True)
    write_jsonl(os.path.join(output_dir, RECORD_FILE), records)


def own_text_answers(model, processor, rows: list[dict], domain: str, *, model_name: str, max_new_tokens: int,
                     batch_size: int, previous: list[dict] | None = None, progress: bool = True) -> list[dict]:
    """One record per row: its greedy text-prompt completion and the reward it earns (example id, length, model).

    `previous` records of exactly these rows and this model are returned as they are, without decoding.
    """
    from data_gen.prompts import DEFAULT_STYLE, build_prompt
    from inference.generate import generate_responses
    from rewards import REWARDS
    from sft_warmup.demonstrations import REWARD_FOR_DOMAIN

    if not rows:
        raise UsageError("no training rows to distil")
    wanted = [(str(row["example_id"]), len(row["actions"])) for row in rows]
    if previous and [(r.get("example_id"), r.get("num_actions")) for r in previous] == wanted and \
            all(r.get("model") == model_name for r in previous):
        return previous
    prompts = [build_prompt(row, domain, style=DEFAULT_STYLE, modality="text") for row in rows]
    completions = generate_responses(model, processor, prompts, max_new_tokens=max_new_tokens,
                                     batch_size=batch_size, progress=progress)
    scores = REWARDS[REWARD_FOR_DOMAIN[domain]](completions, final_state=[row["final_state"] for row in rows])
    return [{"example_id": example_id, "num_actions": length, "model": model_name, "reward": score,
             "completion": completion.strip()}
            for (example_id, length), completion, score in zip(wanted, completions, scores)]


def kept_answers(records: list[dict]) -> dict[str, str]:
    """{example_id: completion} of the records whose answer scored 1.0; an error when there is none."""
    kept = {r["example_id"]: r["completion"] for r in records if r["reward"] == 1.0}
    logger.warning("self-distillation: %d of %d text-prompt answers are correct and become image-prompt targets",
                   len(kept), len(records))
    if not kept:
        raise UsageError(f"self-distillation: none of the model's {len(records)} text-prompt answers is correct; "
                         "there is nothing to distil (train the text task first)")
    return kept
