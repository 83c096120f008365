"""The official MET-Bench datasets on the hub, at the revisions the benchmark's evaluator pins."""

from __future__ import annotations

import datasets

from data_gen.errors import DataGenError
from data_gen.schema import check_domain

CONFIG = "full"
HUB_IDS = {"chess": "vanyacohen/MET-Bench-Chess", "shell": "vanyacohen/MET-Bench-Shell"}
REVISIONS = {
    "chess": "904aa58057bf84e0521424f8578f1cae6e6a8ac6",
    "shell": "69dc45b9a0bbf57c3104fca0fc647669bdbf744a",
}


def load_official(domain: str, split: str = "test", path: str | None = None, revision: str | None = None,
                  cache_dir: str | None = None) -> datasets.Dataset:
    """One split of the official data; `path` points at a local copy laid out like the hub repository."""
    check_domain(domain)
    source = path or HUB_IDS[domain]
    kwargs = {"cache_dir": cache_dir}
    if path is None:
        kwargs["revision"] = revision or REVISIONS[domain]
    try:
        return datasets.load_dataset(source, CONFIG, split=split, **kwargs)
    except Exception as exc:  # the hub, the cache and the parser all raise their own types
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        where = source if path else f"{source}@{kwargs['revision'][:8]}"
        raise DataGenError(
            f"cannot load official {domain} data {where} (split {split!r}): {reason} "
            "(pass a local path, or unset HF_HUB_OFFLINE to download it)"
        ) from None
