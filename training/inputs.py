"""The starting model and the dataset of a training run, made in process when a tiny recipe asks for them."""

from __future__ import annotations

import logging
import os
from pathlib import Path

from training.args import ConfigError

logger = logging.getLogger(__name__)


def ensure_model(script_args, model_args, seed: int) -> str:
    """model_name_or_path, or the tiny model to start from instead (built once, with `seed`), recorded in model_args.

    With tiny_model_family set, a model_name_or_path that is unset or names a folder holding no model (say, a
    warm-up that has not been run) is replaced by the tiny model in tiny_model_dir (default: model_name_or_path
    itself, or runs/tiny_models/FAMILY_SIZE when it is unset).
    """
    wanted = model_args.model_name_or_path
    family = script_args.tiny_model_family
    if family is None or (wanted and os.path.isfile(os.path.join(wanted, "config.json"))):
        return wanted
    from models.tiny import build_tiny_model

    folder = script_args.tiny_model_dir or wanted or f"runs/tiny_models/{family}_{script_args.tiny_model_size}"
    if folder == wanted and os.path.exists(wanted):
        return wanted  # never replace a folder that is not ours; loading it says what is wrong
    try:
        build_tiny_model(folder, family=family, size=script_args.tiny_model_size, seed=seed)  # reuses a complete one
    except ValueError as error:  # the folder holds another family or size
        raise ConfigError("tiny_model_dir" if script_args.tiny_model_dir else "model_name_or_path", str(error))
    if wanted and folder != wanted:
        logger.warning("no model in %s: starting from the tiny %s model in %s", wanted, family, folder)
    model_args.model_name_or_path = str(folder)  # run_info.json records the model actually trained
    return model_args.model_name_or_path


def ensure_dataset(script_args) -> str | None:
    """The dataset folder to read, generated first when asked and absent; None for the official data."""
    path = script_args.dataset_path
    if path is None or os.path.exists(path):
        return path
    if not script_args.generate_data_if_missing:
        raise ConfigError("dataset_path", f"no dataset at {path} (generate_data_if_missing: true makes one there)")
    from data_gen.generate import generate_dataset

    train, validation, test = script_args.generate_counts
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    generate_dataset(script_args.domain, path, train=train, validation=validation, test=test,
                     num_actions=script_args.generate_num_actions or script_args.num_actions,
                     seed=script_args.generate_seed, images="lazy", image_size=script_args.image_size or 448)
    return path


def prepare_inputs(script_args, training_args, model_args) -> str | None:
    """Build what is missing (the main process first, the others then find complete folders); returns the dataset
    folder (None: the official data)."""
    with training_args.main_process_first(desc="preparing the dataset and model", local=True):
        dataset_path = ensure_dataset(script_args)
        ensure_model(script_args, model_args, seed=training_args.seed)
        return dataset_path
