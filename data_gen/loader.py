"""The one loader every stage uses: our folders (lazy or embedded images) and the official data alike.

Rows come out in the MET-Bench schema with `image_actions` as PIL images; lazy datasets render them
on access through `with_transform`, byte for byte the images the embedded mode stores.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import datasets

from data_gen.errors import DataGenError
from data_gen.render import DEFAULT_IMAGE_SIZE, render_action
from data_gen.schema import COLUMNS, SPLITS, check_domain

METADATA_FILE = "data_gen.json"


def read_metadata(path: str | os.PathLike) -> dict | None:
    """The generator's metadata of a folder we wrote (None for other folders)."""
    file = Path(path) / METADATA_FILE
    return json.loads(file.read_text()) if file.is_file() else None


class RenderImageActions:
    """Transform that adds `image_actions` rendered from `actions` (a class, so it pickles and hashes)."""

    def __init__(self, domain: str, image_size: int):
        self.domain, self.image_size = domain, image_size

    def __call__(self, batch: dict) -> dict:
        if "actions" not in batch or len(batch) == 1:  # a single-column query must return that column only
            return batch
        images = [[render_action(self.domain, a, self.image_size) for a in acts] for acts in batch["actions"]]
        out = {c: batch[c] for c in COLUMNS if c in batch and c != "image_actions"}
        return _in_schema_order({**out, "image_actions": images}, batch)


class ResizeImageActions:
    """Transform that resizes stored images to a requested size."""

    def __init__(self, image_size: int):
        self.image_size = image_size

    def __call__(self, batch: dict) -> dict:
        if "image_actions" not in batch:
            return batch
        size = (self.image_size, self.image_size)
        batch["image_actions"] = [[im if im.size == size else im.resize(size) for im in ims]
                                  for ims in batch["image_actions"]]
        return batch


def _in_schema_order(columns: dict, batch: dict) -> dict:
    ordered = {c: columns[c] for c in COLUMNS if c in columns}
    ordered.update({k: v for k, v in batch.items() if k not in ordered})
    return ordered


def _finish(ds: datasets.Dataset, domain: str, images: bool, image_size: int | None, lazy: bool,
            stored_size: int | None) -> datasets.Dataset:
    if not images:
        return ds.remove_columns("image_actions") if "image_actions" in ds.column_names else ds
    if lazy:
        return ds.with_transform(RenderImageActions(domain, image_size or stored_size or DEFAULT_IMAGE_SIZE))
    if image_size is not None and image_size != stored_size:
        return ds.with_transform(ResizeImageActions(image_size))
    return ds


def _is_our_folder(path: str) -> bool:
    return (Path(path) / "dataset_dict.json").is_file() or (Path(path) / "dataset_info.json").is_file()


def check_dataset_folder(path: str) -> None:
    """DataGenError naming what is missing unless `path` is a folder written by data_gen or a local copy of the
    official layout (the hub repository's `full/` folder of data files)."""
    folder = Path(path)
    if not folder.is_dir():
        raise DataGenError(f"dataset folder not found: {path}")
    if _is_our_folder(path) or ((folder / "full").is_dir() and any((folder / "full").iterdir())):
        return
    raise DataGenError(f"{path} holds no dataset: neither a folder written by python -m data_gen (no "
                       "dataset_dict.json) nor a copy of the official MET-Bench layout (no full/ folder of data files)")


def _load_folder(path: str) -> datasets.DatasetDict:
    loaded = datasets.load_from_disk(path)
    return datasets.DatasetDict({"test": loaded}) if isinstance(loaded, datasets.Dataset) else loaded


def _renders_lazily(meta: dict, loaded: datasets.DatasetDict) -> bool:
    """Whether the folder's images are drawn from the actions on load, rather than stored."""
    return meta.get("images") == "lazy" or "image_actions" not in loaded[next(iter(loaded))].column_names


def load_dataset_dict(path: str | os.PathLike, images: bool = True,
                      image_size: int | None = None) -> datasets.DatasetDict:
    """All splits of a folder written by `python -m data_gen`."""
    path = str(path)
    if not _is_our_folder(path):
        raise DataGenError(f"{path} is not a dataset folder written by data_gen (no dataset_dict.json)")
    meta = read_metadata(path) or {}
    loaded = _load_folder(path)
    domain = meta.get("domain") or infer_domain(loaded[next(iter(loaded))])
    lazy = _renders_lazily(meta, loaded)
    stored = meta.get("image_size")
    return datasets.DatasetDict({s: _finish(ds, domain, images, image_size, lazy, stored) for s, ds in loaded.items()})


class ActionDrawer:
    """Draws any action exactly as `load_split(path, image_size=image_size)` shows that action's image: rendered at
    the requested size where the folder renders lazily, else at the stored size and resized as the loader resizes.
    Only for folders written by data_gen: the official images come from another renderer."""

    def __init__(self, domain: str, path: str | os.PathLike | None, image_size: int | None = None):
        check_domain(domain)
        if path is None or not _is_our_folder(str(path)):
            raise DataGenError(f"drawn actions match only folders written by python -m data_gen, not {path or 'the official data'}")
        meta = read_metadata(path) or {}
        stored = meta.get("image_size") or DEFAULT_IMAGE_SIZE
        lazy = _renders_lazily(meta, _load_folder(str(path)))
        self.domain = domain
        self.draw_size = (image_size or stored) if lazy else stored
        self.size = image_size or stored

    def __call__(self, action: str):
        image = render_action(self.domain, action, self.draw_size)
        size = (self.size, self.size)
        return image if image.size == size else image.resize(size)  # as ResizeImageActions


def infer_domain(ds: datasets.Dataset) -> str:
    dtype = getattr(ds.features["initial_state"], "dtype", "")
    return "chess" if dtype in ("string", "large_string") else "shell"


def load_split(domain: str, path: str | None = None, split: str = "test", images: bool = True,
               image_size: int | None = None, revision: str | None = None) -> datasets.Dataset:
    """One split: official hub data when `path` is None, else our folder or a local copy of the hub layout."""
    check_domain(domain)
    if path is not None and not os.path.exists(path):
        raise DataGenError(f"dataset path not found: {path}")
    if path is not None:
        check_dataset_folder(path)
    if path is not None and _is_our_folder(path):
        meta = read_metadata(path) or {}
        if meta.get("domain") not in (None, domain):
            raise DataGenError(f"{path} holds {meta['domain']} data, not {domain}")
        splits = load_dataset_dict(path, images=images, image_size=image_size)
        if split not in splits:
            raise DataGenError(f"{path} has no split {split!r} (it has {', '.join(splits)})")
        return splits[split]
    if split not in SPLITS:
        raise DataGenError(f"unknown split {split!r} (choose from {', '.join(SPLITS)})")
    from data_gen.official import load_official

    ds = load_official(domain, split=split, path=path, revision=revision)
    return _finish(ds, domain, images, image_size, lazy="image_actions" not in ds.column_names, stored_size=None)
