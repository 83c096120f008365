"""`python -m data_gen export DIR --output-dir OUT`: a data_gen folder in the layout of the MET-Bench hub repositories.

The hub layout is what the authors' evaluator reads: config `full`, one set of parquet shards per split
(`full/{split}-00000-of-0000N.parquet`), `image_actions` a sequence of `datasets.Image` holding PNG bytes, and a
README.md whose YAML header declares the config. A lazy folder (no stored images) gets its images drawn here,
byte for byte the ones `--images embed` would store. The result loads with this project's loader
(`load_split(domain, path=OUT)`) and with `datasets.load_dataset("parquet", data_files=...)`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from common.files import replacing_folder

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IMAGES_PER_SHARD = 20_000  # at 448 px, some tens to a few hundred MB per shard
ROWS_PER_WRITE = 64


def _png(value, domain: str, action: str, size: int) -> dict:
    """A stored image as {"bytes": PNG, "path": None}; other encodings are re-encoded as PNG."""
    from data_gen.render import encode_png, encoded_action

    if value is None:
        return {"bytes": encoded_action(domain, action, size), "path": None}
    data = value.get("bytes") if isinstance(value, dict) else None
    if data is None or not data.startswith(PNG_SIGNATURE):
        import io

        from PIL import Image

        image = Image.open(io.BytesIO(data)) if data is not None else Image.open(value["path"])
        data = encode_png(image.convert("RGB"))
    return {"bytes": data, "path": None}


def _write_split(ds, domain: str, size: int, folder: Path, split: str, rows_per_shard: int) -> list[str]:
    import datasets
    import pyarrow as pa
    import pyarrow.parquet as pq

    from data_gen.schema import TEXT_COLUMNS, features_for

    features = features_for(domain, with_images=True)
    raw = ds.with_format(None)  # stored values, without the loader's rendering or decoding
    has_images = "image_actions" in raw.column_names
    if has_images:  # the stored bytes as they are: no decoding
        raw = raw.cast_column("image_actions", datasets.List(datasets.Image(decode=False)))
    shards = max(1, -(-len(raw) // rows_per_shard))
    names = []
    for shard in range(shards):
        name = f"{split}-{shard:05d}-of-{shards:05d}.parquet"
        start, stop = shard * rows_per_shard, min(len(raw), (shard + 1) * rows_per_shard)
        with pq.ParquetWriter(str(folder / name), features.arrow_schema) as writer:
            for first in range(start, stop, ROWS_PER_WRITE):
                batch = raw[first:min(stop, first + ROWS_PER_WRITE)]
                stored = batch["image_actions"] if has_images else [[None] * len(a) for a in batch["actions"]]
                batch = {column: batch[column] for column in TEXT_COLUMNS}
                batch["image_actions"] = [[_png(value, domain, action, size) for value, action in zip(values, actions)]
                                          for values, actions in zip(stored, batch["actions"])]
                encoded = features.encode_batch(batch)
                writer.write_table(pa.Table.from_pydict(encoded, schema=features.arrow_schema))
        names.append(name)
    return names


def _readme(domain: str, splits: list[str], meta: dict) -> str:
    lines = ["---", "configs:", "- config_name: full", "  data_files:"]
    for split in splits:
        lines += [f"  - split: {split}", f"    path: full/{split}-*.parquet"]
    lines += ["---", "", f"# MET-Bench {domain} (generated)", "",
              "Rows in the MET-Bench schema (`example_id`, `initial_state`, `actions`, `image_actions`, `states`, "
              "`final_state`), exported by `python -m data_gen export` in the layout of the official hub "
              "repositories: config `full`, PNG images in `image_actions`.", ""]
    if meta:
        lines += ["Generator settings:", "", "```json", json.dumps(meta, indent=2, sort_keys=True), "```", ""]
    return "\n".join(lines)


def export_dataset(path: str | os.PathLike, out: str | os.PathLike, *, overwrite: bool = False,
                   rows_per_shard: int | None = None) -> dict:
    """Write the hub layout of the data_gen folder `path` to `out` (atomically); returns rows and shards per split.

    A split without rows is left out (the parquet builder of `datasets` cannot load an empty split)."""
    from data_gen.errors import DataGenError
    from data_gen.loader import _is_our_folder, infer_domain, load_dataset_dict, read_metadata
    from data_gen.render import DEFAULT_IMAGE_SIZE

    path, out = Path(path), Path(out)
    if not path.is_dir() or not _is_our_folder(str(path)):
        raise DataGenError(f"{path} is not a dataset folder written by data_gen (no dataset_dict.json)")
    if out.resolve() == path.resolve() or path.resolve() in out.resolve().parents:
        raise DataGenError(f"--output-dir {out} must lie outside the dataset folder {path}")
    if out.exists() and not overwrite:
        raise DataGenError(f"output {out} already exists (pass --overwrite to replace it)")
    if rows_per_shard is not None and (not isinstance(rows_per_shard, int) or rows_per_shard < 1):
        raise DataGenError(f"--rows-per-shard must be >= 1, got {rows_per_shard!r}")
    meta = read_metadata(path) or {}
    splits = dict(load_dataset_dict(path, images=True))  # stored images are copied as they are, lazy ones drawn
    domain = meta.get("domain") or infer_domain(next(iter(splits.values())))
    size = meta.get("image_size") or DEFAULT_IMAGE_SIZE

    out.parent.mkdir(parents=True, exist_ok=True)
    summary = {"domain": domain, "out": str(out), "rows": {}, "shards": {}}
    with replacing_folder(out) as tmp:
        (tmp / "full").mkdir()
        for split, ds in list(splits.items()):
            if len(ds) == 0:  # datasets cannot load a split with no rows from parquet: it is left out
                del splits[split]
                continue
            longest = max((len(a) for a in ds.with_format(None)["actions"]), default=1)
            per_shard = rows_per_shard or max(1, IMAGES_PER_SHARD // max(1, longest))
            summary["shards"][split] = _write_split(ds, domain, size, tmp / "full", split, per_shard)
            summary["rows"][split] = len(ds)
        (tmp / "README.md").write_text(_readme(domain, list(splits), meta), encoding="utf-8")
    return summary
