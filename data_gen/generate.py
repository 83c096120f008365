"""Builds a MET-Bench DatasetDict (train/validation/test) and writes it atomically with save_to_disk."""

from __future__ import annotations

import collections
import contextlib
import itertools
import json
import multiprocessing
import os
import signal
import time
from pathlib import Path
from typing import Iterator

import datasets
import pyarrow as pa

from common.files import replacing_folder
from data_gen import shell
from data_gen.chess_games import per_square_agreement
from data_gen.content_hash import dataset_content_hash
from data_gen.errors import DataGenError
from data_gen.loader import METADATA_FILE
from data_gen.pgn_source import PgnCounts, check_pgn_path
from data_gen.render import encoded_action
from data_gen.schema import MAX_ACTIONS, SPLITS, check_domain, features_for
from data_gen.sources import gc_paused, iter_candidates, make_chunk, pgn_trajectories

PUBLISHED_SIZES = {
    "chess": {"train": 99_000, "validation": 3_000, "test": 3_000},
    "shell": {"train": 50_000, "validation": 1_000, "test": 5_000},
}
IMAGE_MODES = ("lazy", "embed")
_CHUNK = 1_000
_EXTRA_CHUNK = 200
# A random source that keeps producing repeats gives up after this many draws per row asked for.
_DRAWS_PER_ROW = 50


def _check_args(domain, sizes, num_actions, images, image_size, pgn, start_ply, num_proc) -> None:
    check_domain(domain)
    for split, n in sizes.items():
        if not isinstance(n, int) or n < 0:
            raise DataGenError(f"--{split} must be a whole number >= 0, got {n!r}")
    if sum(sizes.values()) == 0:
        raise DataGenError("all splits are empty: ask for at least one row")
    if not isinstance(num_actions, int) or not 1 <= num_actions <= MAX_ACTIONS:
        raise DataGenError(f"--num-actions must be between 1 and {MAX_ACTIONS}, got {num_actions!r}")
    if images not in IMAGE_MODES:
        raise DataGenError(f"--images must be one of {', '.join(IMAGE_MODES)}, got {images!r}")
    if not isinstance(image_size, int) or not 64 <= image_size <= 4096:
        raise DataGenError(f"--image-size must be between 64 and 4096 pixels, got {image_size!r}")
    if start_ply != "random" and (not isinstance(start_ply, int) or start_ply < 0):
        raise DataGenError(f"--start-ply must be 'random' or a whole number >= 0, got {start_ply!r}")
    if num_proc is not None and (not isinstance(num_proc, int) or num_proc < 1):
        raise DataGenError(f"--num-proc must be >= 1, got {num_proc!r}")
    if domain == "shell":
        if pgn is not None:
            raise DataGenError("--pgn only applies to --domain chess")
        if start_ply != 0:
            raise DataGenError("--start-ply only applies to --domain chess")
        possible = shell.count_trajectories(num_actions)
        if sum(sizes.values()) > possible:
            raise DataGenError(
                f"asked for {sum(sizes.values())} unique shell trajectories of {num_actions} actions, "
                f"but only {possible} exist"
            )
    if pgn is not None:
        check_pgn_path(pgn)


_pool_closing = None  # in each worker: the pool's shutdown event


def _init_worker(closing) -> None:
    global _pool_closing
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _pool_closing = closing


def _closing() -> bool:
    """In a worker: has the pool begun to shut down (so that no one will read the task's result)?"""
    return _pool_closing is not None and _pool_closing.is_set()


@contextlib.contextmanager
def _worker_pool(num_proc: int):
    """A fork pool that is shut down with close() and join(), never terminate().

    terminate() with results still in flight can deadlock: the pool's result thread stops reading, a worker
    blocks writing its result into the full pipe while holding the queue's lock, and terminate() waits for that
    lock forever (seen at 64 workers on tiny data). close() and join() let the queued tasks finish instead, so
    callers keep only a few tasks queued (`_in_order`). The workers ignore Ctrl-C, which reaches the whole
    process group: a worker it killed would never report its task, and join() would wait for it forever.
    Instead, on the way out the pool tells its workers it is closing, and the tasks still running or queued
    (whose results no one will read: the run was interrupted or has what it needs) return at their next item,
    so a Ctrl-C waits for a game or an image, not for whole chunks.
    """
    context = multiprocessing.get_context("fork")
    closing = context.Event()
    # A Ctrl-C inside Pool() would leave a half-built pool with no close() and join(): at exit its finalizer
    # terminates it, and waits forever for the queue lock an idle worker holds. Held back until the pool is
    # built, the interrupt is raised inside the `try`, whose `finally` shuts the pool down properly.
    held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        pool = context.Pool(num_proc, initializer=_init_worker, initargs=(closing,))
    except BaseException:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)
        raise
    try:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)  # a Ctrl-C held back meanwhile is raised here
        yield pool
    finally:
        closing.set()
        pool.close()
        pool.join()


def _in_order(pool, function, tasks, in_flight: int) -> Iterator:
    """function(task) for each task, run by the pool's workers and yielded in task order, with at most
    `in_flight` tasks queued or running: a caller that stops early (or is interrupted) waits for those only."""
    tasks = iter(tasks)
    pending = collections.deque(pool.apply_async(function, (task,)) for task in itertools.islice(tasks, in_flight))
    while pending:
        result = pending.popleft().get()
        pending.extend(pool.apply_async(function, (task,)) for task in itertools.islice(tasks, 1))
        yield result


def _draw_chunk(task: tuple) -> list[tuple | None]:
    return make_chunk(task, _closing)


def _random_candidates(domain, seed, num_actions, start_ply, num_proc, total, max_draws) -> Iterator[tuple | None]:
    """Candidates in index order. Workers first get exactly the `total` draws that a duplicate-free run
    needs, then small batches only while the caller still asks for more (to replace duplicates)."""
    args = (num_actions, start_ply)
    if num_proc == 1:
        yield from iter_candidates(domain, seed, 0, max_draws, *args)
        return

    def tasks(begin: int, end: int, step: int) -> list[tuple]:
        return [(domain, seed, b, min(b + step, end), *args) for b in range(begin, end, step)]

    in_flight = 2 * num_proc
    with _worker_pool(num_proc) as pool:
        drawn = min(total, max_draws)
        for chunk in _in_order(pool, _draw_chunk, tasks(0, drawn, _CHUNK), in_flight):
            yield from chunk
        while drawn < max_draws:
            end = min(drawn + num_proc * _EXTRA_CHUNK, max_draws)
            for chunk in _in_order(pool, _draw_chunk, tasks(drawn, end, _EXTRA_CHUNK), in_flight):
                yield from chunk
            drawn = end


def _collect(candidates, sizes: dict) -> tuple[dict, int, set]:
    """First unique trajectories, in order, to train then validation then test (so splits are disjoint)."""
    total = sum(sizes.values())
    order = [s for s in SPLITS for _ in range(sizes[s])]
    taken: dict[str, list] = {s: [] for s in SPLITS}
    seen, duplicates, count = set(), 0, 0
    for item in candidates:  # never asks for a candidate more than it takes: that would set more workers going
        if item is None:
            continue
        key = (item[0], tuple(item[1]))
        if key in seen:
            duplicates += 1
            continue
        seen.add(key)
        taken[order[count]].append(item)
        count += 1
        if count == total:
            break
    return taken, duplicates, seen


def _embed_chunk(task: tuple) -> list[list[dict]]:
    domain, size, action_lists = task
    chunk = []
    for acts in action_lists:
        if _closing():
            break
        chunk.append([{"bytes": encoded_action(domain, a, size), "path": None} for a in acts])
    return chunk


def _embed_images(domain, size, action_lists, num_proc) -> list[list[dict]]:
    tasks = [(domain, size, action_lists[i:i + 200]) for i in range(0, len(action_lists), 200)]
    if num_proc == 1 or len(tasks) == 1:
        chunks = map(_embed_chunk, tasks)
        return list(itertools.chain.from_iterable(chunks))
    with _worker_pool(num_proc) as pool:
        return list(itertools.chain.from_iterable(_in_order(pool, _embed_chunk, tasks, 2 * num_proc)))


def _build_split(domain, split, items, images, image_size, num_proc) -> datasets.Dataset:
    width = max(6, len(str(len(items))))
    columns = {
        "example_id": [f"{domain}-{split}-{i:0{width}d}" for i in range(len(items))],
        "initial_state": [it[0] for it in items],
        "actions": [it[1] for it in items],
    }
    if images == "embed":
        columns["image_actions"] = _embed_images(domain, image_size, columns["actions"], num_proc)
    columns["states"] = [it[2] for it in items]
    columns["final_state"] = [it[2][-1] for it in items]
    features = features_for(domain, images == "embed")
    # Whole columns to Arrow at once, in the stored types (from_dict then only checks them, per column).
    schema = features.arrow_schema
    arrays = {name: pa.array(values, type=schema.field(name).type) for name, values in columns.items()}
    return datasets.Dataset.from_dict(arrays, features=features)


def _baseline(domain: str, test_items: list) -> dict:
    """Game-start (chess: initial board as the answer, per square) or random (shell) baseline of the test split."""
    if not test_items:
        return {}
    if domain == "chess":
        scores = [per_square_agreement(it[0], it[2][-1]) for it in test_items]
        return {"game_start_per_square": sum(scores) / len(scores)}
    same = sum(it[0] == it[2][-1] for it in test_items)
    return {"random": 1 / 3, "initial_shell": same / len(test_items)}


def _write_empty_split(folder: Path, ds: datasets.Dataset) -> None:
    # save_to_disk writes no shard for an empty split, and load_from_disk then fails: write one empty shard.
    name = "data-00000-of-00001.arrow"
    schema = ds.data.schema
    with pa.OSFile(str(folder / name), "wb") as sink, pa.ipc.new_stream(sink, schema) as writer:
        writer.write_batch(pa.RecordBatch.from_pylist([], schema=schema))
    state = json.loads((folder / "state.json").read_text())
    state["_data_files"] = [{"filename": name}]
    (folder / "state.json").write_text(json.dumps(state, indent=2))


def _write_atomically(dataset_dict: datasets.DatasetDict, out: Path, metadata: dict, overwrite: bool) -> None:
    bars_were_off = datasets.utils.are_progress_bars_disabled()
    datasets.disable_progress_bars()
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with replacing_folder(out) as tmp:
            tmp.rmdir()  # save_to_disk makes the folder itself
            dataset_dict.save_to_disk(str(tmp))
            for split, ds in dataset_dict.items():
                if len(ds) == 0:
                    _write_empty_split(tmp / split, ds)
            (tmp / METADATA_FILE).write_text(json.dumps(metadata, indent=2, sort_keys=True) + "\n")
    finally:
        if not bars_were_off:
            datasets.enable_progress_bars()


def generate_dataset(domain: str, out: str | os.PathLike, *, train: int | None = None,
                     validation: int | None = None, test: int | None = None, num_actions: int = 10,
                     seed: int = 0, images: str = "lazy", image_size: int = 448, pgn: str | None = None,
                     start_ply: int | str = 0, num_proc: int | None = None, overwrite: bool = False) -> dict:
    """Generate, verify and write a dataset; returns the summary (rows, baseline, skipped games, hash).

    Sizes left as None take the published split sizes. Raises DataGenError on bad input before writing.
    """
    started = time.perf_counter()
    check_domain(domain)
    given = {"train": train, "validation": validation, "test": test}
    sizes = {s: PUBLISHED_SIZES[domain][s] if n is None else n for s, n in given.items()}
    _check_args(domain, sizes, num_actions, images, image_size, pgn, start_ply, num_proc)
    out = Path(out)
    if out.exists() and not overwrite:
        raise DataGenError(f"output {out} already exists (pass --overwrite to replace it)")
    folder = next((parent for parent in out.parents if parent.exists()), None)  # missing ones are made at the end
    if folder is not None and not folder.is_dir():
        raise DataGenError(f"cannot write {out}: {folder} is a file, not a folder")
    total = sum(sizes.values())
    if num_proc is None:
        num_proc = 1 if total * num_actions < 20_000 else min(os.cpu_count() or 1, 8)

    with gc_paused():
        counts = PgnCounts() if pgn else None
        if pgn:
            candidates = pgn_trajectories(pgn, seed, num_actions, start_ply, counts)
        else:
            max_draws = max(10 * _CHUNK, _DRAWS_PER_ROW * total)
            candidates = _random_candidates(domain, seed, num_actions, start_ply, num_proc, total, max_draws)
        with contextlib.closing(candidates):  # stops the workers (and closes the PGN file) once enough are taken
            taken, duplicates, seen = _collect(candidates, sizes)
        found = sum(len(v) for v in taken.values())
        if len(seen) != found:
            raise AssertionError("splits are not disjoint and duplicate-free")  # _collect guarantees this
        if found < total:
            where = f"the PGN file has only {found} usable games" if pgn else f"only {found} were found"
            raise DataGenError(f"asked for {total} unique trajectories of {num_actions} actions, but {where}")

        splits = {s: _build_split(domain, s, taken[s], images, image_size, num_proc) for s in SPLITS}
        dataset_dict = datasets.DatasetDict(splits)
        summary = {
            "domain": domain,
            "rows": {s: len(ds) for s, ds in splits.items()},
            "unique_prefixes": {s: len(taken[s]) for s in SPLITS},  # each taken trajectory is new (_collect)
            "num_actions": num_actions,
            "duplicates_skipped": duplicates,
            "baseline_test": _baseline(domain, taken["test"]),
            "source": "pgn" if pgn else ("builtin" if domain == "chess" else "random-swaps"),
            "content_hash": dataset_content_hash(dataset_dict),
        }
        if counts is not None:
            summary["pgn_games"] = {"read": counts.read, "malformed": counts.malformed, "too_short": counts.too_short}
        metadata = {"format": "met-grpo-data-gen/1", "domain": domain, "images": images, "image_size": image_size,
                    "num_actions": num_actions, "seed": seed, "start_ply": start_ply,
                    "pgn": os.path.basename(pgn) if pgn else None, **{k: summary[k] for k in ("rows", "source", "content_hash")}}
        _write_atomically(dataset_dict, out, metadata, overwrite)
    summary["seconds"] = round(time.perf_counter() - started, 2)
    summary["out"] = str(out)
    return summary
