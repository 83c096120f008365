"""Cross-modal evaluation during GRPO: greedy decoding of a fixed validation subset in several modalities."""

from __future__ import annotations

import json
import logging
import os

from transformers import Trainer, TrainerCallback

from common.files import write_jsonl
from grpo.config import modality_key
from grpo.report import (
    EVAL_LOG_NAME,
    REPRESENTATIONS_KIND,
    read_eval_lines,
    read_representation_lines,
    write_cross_modal_report,
)

logger = logging.getLogger(__name__)


class CrossModalEvalCallback(TrainerCallback):
    """Before training, every `every_steps` steps and at the end, decode `source` in each of `settings`.

    `settings` are (modality, image_fraction) pairs. Each evaluation appends one line per setting to
    `output_dir/cross_modal_eval.jsonl` and logs `cross_modal/<domain>-<key>/<metric>` through the trainer's
    loggers. Call `bind(trainer)` once the trainer exists.
    """

    def __init__(self, source, processor, *, domain: str, settings: list[tuple[str, float | None]],
                 every_steps: int, max_new_tokens: int, batch_size: int, output_dir: str,
                 eval_on_start: bool = True, trained_modality: str | None = None,
                 representation_count: int | None = None):
        self.source = source
        self.processor = processor
        self.domain = domain
        self.settings = settings
        self.every_steps = every_steps
        self.max_new_tokens = max_new_tokens
        self.batch_size = batch_size
        self.output_dir = output_dir
        self.path = os.path.join(output_dir, EVAL_LOG_NAME)
        self.eval_on_start = eval_on_start
        self.trained_modality = trained_modality
        self.trainer = None
        self._done: set[tuple[int, str]] = set()
        self._last_step_evaluated = None
        self._targets = [(row["final_state"], row["initial_state"]) for row in source.rows]
        self.representation_count = representation_count  # None: no representation comparison
        self._represented: set[int] = set()

    def bind(self, trainer) -> CrossModalEvalCallback:
        self.trainer = trainer
        return self

    # -- scheduling -------------------------------------------------------------------------------------
    def on_train_begin(self, args, state, control, **kwargs):
        if state.is_world_process_zero:
            os.makedirs(self.output_dir, exist_ok=True)
            if state.global_step == 0:  # a new run starts a new log: no earlier run's rows are ever its own
                write_jsonl(self.path, [])
            # A resumed run finds the rows up to its checkpoint (training.output_dir trims the later ones).
            self._done = {(line["step"], self._line_key(line)) for line in read_eval_lines(self.path)}
            self._represented = {line["step"] for line in read_representation_lines(self.path)}
        if state.global_step == 0 and self.eval_on_start:
            reason = self._start_skip_reason()
            if reason:
                logger.warning("cross-modal evaluation at step 0 skipped: %s", reason)
            else:
                self.evaluate(state.global_step)

    def on_step_end(self, args, state, control, **kwargs):
        due = self.every_steps and state.global_step % self.every_steps == 0
        if due or state.global_step >= state.max_steps:
            self.evaluate(state.global_step)

    def on_train_end(self, args, state, control, **kwargs):
        if self._last_step_evaluated != state.global_step:
            self.evaluate(state.global_step)
        if state.is_world_process_zero:
            write_cross_modal_report(self.output_dir, self.domain, trained_modality=self.trained_modality)

    # -- evaluation ---------------------------------------------------------------------------------------
    @staticmethod
    def _line_key(line: dict) -> str:
        return modality_key(line["modality"], line.get("image_fraction"))

    @staticmethod
    def _quantized_on_cpu(model) -> bool:
        base = model.get_base_model() if hasattr(model, "get_base_model") else model
        quantized = getattr(base, "is_loaded_in_4bit", False) or getattr(base, "is_loaded_in_8bit", False)
        return quantized and base.device.type == "cpu"

    def _start_skip_reason(self) -> str | None:
        if self._quantized_on_cpu(self.trainer.accelerator.unwrap_model(self.trainer.model)):
            return ("bitsandbytes on CPU turns a 4-bit layer whose first forward runs in eval mode into an "
                    "inference-only one (its LoRA would get no gradients), so the base model is not decoded; "
                    "the first evaluation after training starts stands in for it")
        return None

    def _pending(self, step: int) -> list[tuple[str, float | None]]:
        return [s for s in self.settings if (step, modality_key(*s)) not in self._done]

    def evaluate(self, step: int) -> None:
        from accelerate.utils import broadcast_object_list

        from inference.validation import decode_during_training

        accelerator = self.trainer.accelerator
        self._last_step_evaluated = step
        wanted = self.representation_count is not None and step not in self._represented
        pending = [(self._pending(step), wanted) if accelerator.is_main_process else None]
        if accelerator.num_processes > 1:
            broadcast_object_list(pending)
        pending, wanted = pending[0]
        if not pending and not wanted:
            return
        results = decode_during_training(self.trainer, lambda model: (self.measure(model, pending),
                                                                      self.represent(model) if wanted else None))
        if accelerator.is_main_process:
            accuracy, layers = results
            self._record(step, accuracy, layers)

    def measure(self, model, settings: list[tuple[str, float | None]]) -> list[tuple[tuple[str, float | None], dict]]:
        """(setting, rewards.aggregate figures) for each setting that could be decoded."""
        return [(s, figures) for s in settings if (figures := self._try_score(model, *s)) is not None]

    def represent(self, model) -> list[dict]:
        """Per-layer records of inference.representations for the first `representation_count` trajectories."""
        from inference.representations import represent

        rows = [self.source.row(i, with_images=True) for i in range(min(self.representation_count, len(self.source)))]
        return represent(model, self.processor, rows, self.domain, batch_size=self.batch_size).records

    def _try_score(self, model, modality: str, image_fraction: float | None) -> dict | None:
        if not self._quantized_on_cpu(model):
            return self._score(model, modality, image_fraction)
        try:
            return self._score(model, modality, image_fraction)
        except RuntimeError as error:  # bitsandbytes' CPU inference kernels reject some small layer shapes
            logger.warning("cross-modal evaluation of %s skipped: 4-bit decoding on CPU failed (%s)",
                           modality_key(modality, image_fraction), str(error).splitlines()[0])
            return None

    def _score(self, model, modality: str, image_fraction: float | None) -> dict:
        from inference.validation import decode_and_score

        return decode_and_score(model, self.processor, self.domain,
                                lambda i: self.source.prompt_for(i, modality, image_fraction), self._targets,
                                max_new_tokens=self.max_new_tokens, batch_size=self.batch_size)

    def _record(self, step: int, results: list[tuple[tuple[str, float | None], dict]],
                layers: list[dict] | None = None) -> None:
        metrics = {}
        with open(self.path, "a") as handle:
            for (modality, image_fraction), figures in results:
                line = eval_line(step, self.domain, modality, image_fraction, figures)
                handle.write(json.dumps(line) + "\n")
                self._done.add((step, modality_key(modality, image_fraction)))
                prefix = f"cross_modal/{self.domain}-{modality_key(modality, image_fraction)}"
                metrics.update({f"{prefix}/{name}": value for name, value in figures.items()
                                if isinstance(value, (int, float))})
            if layers is not None:
                handle.write(json.dumps(representation_line(step, self.domain, layers)) + "\n")
                self._represented.add(step)
                for layer in layers:
                    prefix = f"cross_modal/{self.domain}-representations/layer{layer['layer']}"
                    metrics.update({f"{prefix}/{name}": layer[name] for name in REPRESENTATION_FIGURES
                                    if layer.get(name) is not None})
            handle.flush()
            os.fsync(handle.fileno())
        # transformers' own log (not GRPOTrainer.log, which would flush TRL's metrics mid-window) reaches
        # every `report_to` logger and the trainer's log_history. Its on_log clears `should_log`, which would
        # drop this step's regular training log (loss, rewards), so the flag is put back.
        control = self.trainer.control
        should_log = control.should_log
        Trainer.log(self.trainer, metrics)
        control.should_log = should_log


# What a representation line keeps per layer (the action-span pooling; the full records are in the analysis).
REPRESENTATION_FIGURES = ("cka", "cka_shuffled", "mean_cosine", "probe_text_to_image", "probe_image_to_text",
                          "probe_same_modality", "probe_chance")


def representation_line(step: int, domain: str, layers: list[dict]) -> dict:
    """One line of cross_modal_eval.jsonl holding the text-vs-image representation figures of every layer."""
    return {"step": step, "domain": domain, "kind": REPRESENTATIONS_KIND, "pooling": "action_mean",
            "layers": [{"layer": layer["layer"], **{name: layer.get(name) for name in REPRESENTATION_FIGURES}}
                       for layer in layers]}


def eval_line(step: int, domain: str, modality: str, image_fraction: float | None, figures: dict) -> dict:
    """One line of cross_modal_eval.jsonl: where it was measured, then rewards.aggregate's figures."""
    line = {"step": step, "domain": domain, "modality": modality}
    if modality == "mixed":
        line["image_fraction"] = image_fraction
    line.update(figures)
    return line

