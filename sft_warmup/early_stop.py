"""Stop the warm-up once it tracks well enough, and leave the rest of the task to GRPO.

A warm-up that stops too early gives GRPO groups with no reward spread; one that solves the task leaves GRPO
nothing to do. Where that boundary lies depends on the model and the seed, so the warm-up can watch greedy
accuracy on the validation split (never the test split) and stop as soon as it reaches a threshold.
"""

from __future__ import annotations

import json
import logging
import os

from transformers import TrainerCallback

logger = logging.getLogger(__name__)
LOG_FILE = "warmup_checks.jsonl"


class AccuracyStop(TrainerCallback):
    """Every `every` steps, decode `prompts` greedily; stop training once `metric` >= `threshold` at `after`
    consecutive checks. Once a check reaches `dense_from`, the checks come every `dense_every` steps instead (and
    go back to `every` below it): a warm-up that climbs from chance to the threshold between two checks hands
    GRPO a model with nothing left to fix.

    `metric` is a key of the benchmark's summary (`accuracy`; for chess also `changed_square_accuracy`, which
    a model copying the initial board cannot raise). Each check's line holds accuracy and, for chess, the
    changed-square accuracy too; a tracking check given each prompt's `actions` also logs how many of them the
    answers restate right, overall and by position (`transcribed_actions`, `transcribed_by_position`): a warm-up
    on image actions sits at chance until it reads them in context, and this shows which it reads.
    """

    def __init__(self, prompts: list[dict], targets: list, domain: str, processor, *, threshold: float,
                 every: int, max_new_tokens: int, output_dir: str, task: str = "tracking", metric: str = "accuracy",
                 after: int = 1, actions: list[list[str]] | None = None, dense_from: float | None = None,
                 dense_every: int = 1, start: int = 0):
        self.prompts, self.targets, self.domain, self.processor = prompts, targets, domain, processor
        self.dense_from, self.dense_every, self.start = dense_from, dense_every, start
        self.cadence: int | None = None  # steps between checks from here on; set at the first step of a run
        self.actions = actions
        self.task, self.metric, self.after = task, metric, after
        self.threshold, self.every, self.max_new_tokens = threshold, every, max_new_tokens
        self.path = os.path.join(output_dir, LOG_FILE)
        self.stopped_at: int | None = None
        self.trainer = None

    def bind(self, trainer) -> AccuracyStop:
        self.trainer = trainer
        return self

    @classmethod
    def from_script_args(cls, script_args, processor, dataset_path: str | None, output_dir: str) -> AccuracyStop:
        from data_gen.loader import load_split
        from data_gen.mixing import row_modality
        from data_gen.prompts import DEFAULT_STYLE, build_prompt
        from data_gen.schema import balance_openings, select_prefixes

        task = getattr(script_args, "task", "tracking")
        check_modality = getattr(script_args, "stop_check_modality", None) or script_args.modality
        images = check_modality != "text" or task == "perception"
        rows = load_split(script_args.domain, path=dataset_path, split="validation", images=images,
                          image_size=script_args.image_size)
        if task == "perception":
            return cls.for_perception(script_args, rows, processor, output_dir)
        count = min(script_args.stop_check_examples, len(rows))
        if getattr(script_args, "stop_check_balanced", False):
            selected = balance_openings(select_prefixes(rows, script_args.num_actions, None), count)
        else:
            selected = select_prefixes(rows, script_args.num_actions, count)
        prompts = []
        for row in selected:
            modality, fraction = row_modality(str(row["example_id"]), check_modality, script_args.image_fraction,
                                              getattr(script_args, "mix_per", "action"))
            prompts.append(build_prompt(row, script_args.domain, style=DEFAULT_STYLE, modality=modality,
                                        image_fraction=fraction))
        return cls(prompts, [(row["final_state"], row["initial_state"]) for row in selected], script_args.domain,
                   processor, threshold=script_args.stop_at_accuracy, every=script_args.stop_check_every,
                   max_new_tokens=script_args.stop_check_max_new_tokens, output_dir=output_dir,
                   metric=script_args.stop_metric, after=script_args.stop_after_checks,
                   actions=[list(row["actions"]) for row in selected], **cls._cadence_args(script_args))

    @classmethod
    def for_perception(cls, script_args, rows, processor, output_dir: str) -> AccuracyStop:
        """Checks on the validation split's first distinct action images: is each read back as its action?"""
        from data_gen.prompts import build_perception_prompt
        from data_gen.schema import truncate_row

        prompts, targets, seen = [], [], set()
        for index in range(len(rows)):
            row = truncate_row(rows[index], script_args.num_actions)
            for action, image in zip(row["actions"], row["image_actions"]):
                if action not in seen:
                    seen.add(action)
                    prompts.append(build_perception_prompt(script_args.domain, image))
                    targets.append(action)
            if len(prompts) >= script_args.stop_check_examples:
                break
        count = script_args.stop_check_examples
        return cls(prompts[:count], targets[:count], script_args.domain, processor,
                   threshold=script_args.stop_at_accuracy, every=script_args.stop_check_every,
                   max_new_tokens=script_args.stop_check_max_new_tokens, output_dir=output_dir, task="perception",
                   after=script_args.stop_after_checks, **cls._cadence_args(script_args))

    @staticmethod
    def _cadence_args(script_args) -> dict:
        return {"dense_from": getattr(script_args, "stop_check_dense_from", None),
                "dense_every": getattr(script_args, "stop_check_dense_every", 1),
                "start": getattr(script_args, "stop_check_from", 0)}

    def measure(self, model) -> dict:
        """The check's metrics: {"accuracy": ...} (chess: and "changed_square_accuracy"; with actions, the
        transcription figures)."""
        from inference.generate import generate_responses
        from inference.validation import score_responses
        from rewards.transcription import transcription_by_position, transcription_rate

        responses = generate_responses(model, self.processor, self.prompts, max_new_tokens=self.max_new_tokens,
                                       batch_size=max(1, min(len(self.prompts), 128)), progress=False)
        if self.task == "perception":
            # the demonstrations answer with the action's text and nothing else: so must the model
            hits = [response.strip() == target for response, target in zip(responses, self.targets)]
            return {"accuracy": sum(hits) / len(hits) if hits else 0.0}
        summary = score_responses(self.domain, responses, self.targets)
        keys = ("accuracy", "changed_square_accuracy") if self.domain == "chess" else ("accuracy",)
        metrics = {key: summary.get(key) or 0.0 for key in keys}
        if self.actions is not None:
            records = [{"response": r, "actions": a} for r, a in zip(responses, self.actions)]
            metrics["transcribed_actions"] = transcription_rate(records, self.domain)
            metrics["transcribed_by_position"] = [None if v is None else round(v, 4)
                                                  for v in transcription_by_position(records, self.domain)]
        return metrics

    def _record(self, step: int, metrics: dict) -> tuple[bool, int]:
        """Main process: log the check; say whether to stop, and in how many steps to check next."""
        with open(self.path, "a") as handle:
            handle.write(json.dumps({"step": step, **metrics, "count": len(self.prompts)}) + "\n")
        if self._streak() < self.after:
            return False, self._cadence_after(metrics.get(self.metric) or 0.0)
        logger.warning("warm-up stopped at step %d: validation %s %.3f >= %.3f (%d check(s) in a row)", step,
                       self.metric, metrics[self.metric], self.threshold, self.after)
        return True, self.every

    def _cadence_after(self, value: float) -> int:
        return self.dense_every if self.dense_from is not None and value >= self.dense_from else self.every

    def _logged_cadence(self) -> int:
        """Main process: the cadence the checks already logged call for (a resumed run goes on as it was)."""
        values = self._logged_values()
        return self._cadence_after(values[-1]) if values else self.every

    def _streak(self) -> int:
        """Checks at or above the threshold at the end of the log: read back from the file, so that a resumed
        run counts the checks made before its checkpoint."""
        values = self._logged_values()
        streak = 0
        for value in reversed(values):
            if value < self.threshold:
                break
            streak += 1
        return streak

    def _logged_values(self) -> list[float]:
        if not os.path.exists(self.path):
            return []
        with open(self.path) as handle:
            return [json.loads(line).get(self.metric) or 0.0 for line in handle if line.strip()]

    def on_step_end(self, args, state, control, **kwargs):
        from inference.validation import decode_during_training
        from training.distributed import decide_on_main

        # Decided on the main process and sent to the others: every process checks at the same steps and stops
        # after the same step (a process that trained on alone would wait forever for the others' gradients).
        if self.cadence is None:
            self.cadence = decide_on_main(self._logged_cadence)
        if state.global_step < self.start or state.global_step % self.cadence:
            return
        metrics = decode_during_training(self.trainer, self.measure)  # the main process's figures, None elsewhere
        stop, self.cadence = decide_on_main(lambda: self._record(state.global_step, metrics))
        if stop:
            self.stopped_at = state.global_step
            control.should_training_stop = True
