"""What a training run does with its output_dir: continue the run in it, start it again, or refuse in one line.

- `resume_from_checkpoint` (true: the last complete checkpoint in output_dir; or a checkpoint folder in it):
  continue; the step logs lose the lines written after that checkpoint, so the resumed steps write them once. With
  `true` and no complete checkpoint yet, the run in output_dir starts again from step 0.
- `overwrite_output_dir`: the run in output_dir is removed, then a new one starts.
- neither: output_dir must be absent or empty. A new run never picks up an old run's evaluation rows, samples or
  checkpoints.
Only a folder that holds a run (its run_info.json) is ever emptied; anything else is refused.
"""

from __future__ import annotations

import logging
import os
import shutil
from dataclasses import dataclass

from common.files import read_jsonl, write_jsonl
from training.args import ConfigError
from training.checkpoints import STATE_FILE, checkpoints, remove_incomplete_checkpoints, resolve_resume

logger = logging.getLogger(__name__)
RUN_MARKER = "run_info.json"


@dataclass(frozen=True)
class Plan:
    """What to do with output_dir, decided before anything is changed (see `apply`)."""

    output_dir: str
    resume: str | None = None  # the checkpoint to resume from
    resume_step: int | None = None
    clear: bool = False  # remove the run in output_dir first

    def apply(self, step_logs: dict[str, bool]) -> str | None:
        """Carry the plan out (the main process, the others wait); returns the checkpoint to resume from.

        `step_logs`: the run's JSONL logs by file name, each with trim_step_log's `written_before_save`. Call it
        on every process, after every process has made its plan, and once nothing can fail before training.
        """
        from accelerate import PartialState

        state = PartialState()
        state.wait_for_everyone()
        if state.is_main_process:
            if self.clear:
                logger.warning("removing the run in %s", self.output_dir)
                clear_run(self.output_dir)
            for path in remove_incomplete_checkpoints(self.output_dir):
                logger.warning("removed %s: a checkpoint cut short (no %s)", path, STATE_FILE)
            if self.resume_step is not None:
                for name, before_save in step_logs.items():
                    trim_step_log(os.path.join(self.output_dir, name), self.resume_step, before_save)
        state.wait_for_everyone()
        return self.resume


def _step_of(checkpoint: str) -> int:
    import json

    with open(os.path.join(checkpoint, STATE_FILE)) as handle:
        return int(json.load(handle)["global_step"])


def _holds_run(output_dir: str) -> bool:
    return os.path.isfile(os.path.join(output_dir, RUN_MARKER))


def plan_output_dir(output_dir: str, resume_from_checkpoint, overwrite: bool) -> Plan:
    """The plan for output_dir, changing nothing; ConfigError when the folder cannot be used as asked. Every
    process makes it before any process applies it, so all of them take the same decision."""
    contents = os.listdir(output_dir) if os.path.isdir(output_dir) else []
    if os.path.exists(output_dir) and not os.path.isdir(output_dir):
        raise ConfigError("output_dir", f"{output_dir} is a file, not a folder")
    asked_resume = resume_from_checkpoint not in (None, False) and str(resume_from_checkpoint).lower() not in (
        "false", "none", "")
    if asked_resume and overwrite:
        raise ConfigError("overwrite_output_dir", "give resume_from_checkpoint or overwrite_output_dir, not both")
    if overwrite:
        if contents and not _holds_run(output_dir):
            raise ConfigError("overwrite_output_dir", f"{output_dir} holds files but no run ({RUN_MARKER}): "
                                                      "not removing them; choose an empty or new folder")
        return Plan(output_dir, clear=bool(contents))
    checkpoint = None
    if asked_resume:
        checkpoint = resolve_resume(resume_from_checkpoint, output_dir)
        inside = checkpoint is not None and os.path.dirname(os.path.abspath(checkpoint)) == os.path.abspath(output_dir)
        if checkpoint is None:
            if not contents:
                logger.info("no checkpoint in %s: starting from scratch", output_dir)
                return Plan(output_dir)
            if not _holds_run(output_dir):
                raise ConfigError("resume_from_checkpoint", f"{output_dir} holds neither a checkpoint nor a run")
            logger.warning("no complete checkpoint in %s yet: starting its run again from step 0", output_dir)
            return Plan(output_dir, clear=True)
        if inside:
            step = _step_of(checkpoint)
            newer = [path for s, path, complete in checkpoints(output_dir) if complete and s > step]
            if newer:
                raise ConfigError("resume_from_checkpoint", f"{output_dir} holds {os.path.basename(newer[-1])}, "
                                                            f"newer than {os.path.basename(checkpoint)}: remove it "
                                                            "first, or resume from it")
            return Plan(output_dir, resume=checkpoint, resume_step=step)
        # a checkpoint of another run: its weights and state start a new run in output_dir
    if contents:
        raise ConfigError("output_dir", f"{output_dir} is not empty (it holds {_describe(contents)}): pass "
                                        "--resume_from_checkpoint true to continue its run, or "
                                        "--overwrite_output_dir true to start again")
    return Plan(output_dir, resume=checkpoint)


def _describe(contents: list[str]) -> str:
    shown = sorted(contents)[:3]
    return ", ".join(shown) + (f" and {len(contents) - 3} more" if len(contents) > 3 else "")


def trim_step_log(path: str, step: int, written_before_save: bool) -> None:
    """Keep the lines of a step log that the checkpoint at `step` already covers (a cut last line goes too).

    `written_before_save`: a line of step s is written before checkpoint-s is saved (callbacks at the end of step
    s), so lines up to `step` stay; otherwise (samples of the generation that starts step s + 1) only earlier ones.
    """
    records, cut = read_jsonl(path, lambda line: isinstance(line, dict) and isinstance(line.get("step"), int),
                              "step log line")
    kept = [line for line in records if line["step"] < step + written_before_save]
    if cut or len(kept) != len(records):
        write_jsonl(path, kept)


def clear_run(output_dir: str) -> None:
    """Remove everything in output_dir (a folder holding a run); the folder itself stays."""
    for name in os.listdir(output_dir):
        path = os.path.join(output_dir, name)
        if os.path.isdir(path) and not os.path.islink(path):
            shutil.rmtree(path)
        else:
            os.remove(path)
