"""One benchmark run: select examples, generate (resumably), score, and write the run folder."""

from __future__ import annotations

import json
import random
from pathlib import Path

import datasets

from common.cli import one_line
from common.files import write_json
from evaluation.openai_backend import AuthRejected, RequestRejected
from evaluation.perception import fallback_action_text, image_digest, parse_perceived_action, perception_summary
from evaluation.responses import ResponseFileError, ResponseStore
from evaluation.settings import DEFAULT_MAX_NEW_TOKENS, FEW_SHOT_COUNT, PERCEPTION_MAX_NEW_TOKENS, Setting, file_stem

# Flags that define what a run measures; resuming with other values would mix two runs in one folder.
IDENTITY_KEYS = ("model", "revision", "data", "split", "settings", "limit", "max_new_tokens", "few_shot_seed")


class EvaluationError(Exception):
    """Bad input or an unusable run folder: reported as one line."""


def read_json(path: Path):
    return json.loads(Path(path).read_text(encoding="utf-8"))


def settings_from_config(config: dict) -> dict[str, Setting]:
    return {key: Setting(**value) for key, value in config["settings"].items()}


def stores_for(out_dir: Path, settings: dict[str, Setting]) -> dict[str, ResponseStore]:
    return {key: ResponseStore(Path(out_dir) / "responses" / f"{file_stem(key)}.jsonl") for key in settings}


def load_stores(stores: dict[str, ResponseStore]) -> None:
    for store in stores.values():
        try:
            store.load()
        except ResponseFileError as error:
            raise EvaluationError(str(error)) from None


class RunData:
    """The datasets of a run, loaded once per domain and split."""

    def __init__(self, config: dict):
        self.config = config
        self._datasets: dict[tuple, object] = {}
        self._index: dict[tuple, dict] = {}

    def path_for(self, domain: str) -> str | None:
        """The --data folder of `domain`: a data_gen folder of that domain, or a folder holding `<domain>/`."""
        paths = self.config.get("data")
        if not paths:
            return None
        from data_gen.loader import read_metadata

        paths = [paths] if isinstance(paths, str) else paths
        for path in paths:
            meta = read_metadata(path) if Path(path).is_dir() else None
            if meta and meta.get("domain") == domain:
                return path
            if (Path(path) / domain).is_dir():
                return str(Path(path) / domain)
        if len(paths) == 1 and Path(paths[0]).is_dir() and read_metadata(paths[0]) is None:
            return paths[0]  # a local copy of the official layout
        raise EvaluationError(f"no {domain} dataset in --data {' '.join(paths)} (give its folder or a folder holding {domain}/)")

    def dataset(self, domain: str, split: str, images: bool):
        key = (domain, split, images)
        if key not in self._datasets:
            from data_gen.loader import load_split

            path = self.path_for(domain)
            try:
                self._datasets[key] = load_split(domain, path, split=split, images=images)
            except Exception as error:  # the loader's own message says what is missing
                raise EvaluationError(f"cannot load the {domain} {split} split: {one_line(error)}") from None
        return self._datasets[key]

    def index_of(self, domain: str, split: str) -> dict:
        key = (domain, split)
        if key not in self._index:
            ids = self.dataset(domain, split, False)["example_id"]
            index: dict = {}
            for position, example_id in enumerate(ids):
                index.setdefault(str(example_id), position)
            self._index[key] = index
        return self._index[key]

    def _stored_images(self, domain: str, split: str):
        """The undecoded `image_actions` column of a dataset that stores images; None for lazy datasets."""
        key = (domain, split, "stored")
        if key not in self._datasets:
            raw = self.dataset(domain, split, True).with_format(None)  # without the loader's rendering transform
            has_images = "image_actions" in raw.column_names
            # Arrow rows: the encoded images of one row without decoding any (nor copying the column).
            self._datasets[key] = raw.select_columns(["image_actions"]).with_format("arrow") if has_images else None
        return self._datasets[key]

    def with_images(self, row: dict, domain: str, split: str) -> dict:
        """The (truncated) row with the images of its actions only: official rows hold 100 actions, and
        rendering or decoding all of them for a 10-action setting would cost ten times the work."""
        from data_gen.loader import read_metadata
        from data_gen.render import DEFAULT_IMAGE_SIZE, render_action

        length = len(row["actions"])
        stored = self._stored_images(domain, split)
        if stored is None:
            path = self.path_for(domain)
            size = ((read_metadata(path) or {}) if path else {}).get("image_size") or DEFAULT_IMAGE_SIZE
            images = [render_action(domain, action, size) for action in row["actions"]]
        else:
            position = self.index_of(domain, split)[str(row["example_id"])]
            encoded = stored[position].column("image_actions")[0].values.slice(0, length).to_pylist()
            decoder = datasets.Image()
            images = [decoder.decode_example(value) for value in encoded]
        return dict(row, image_actions=images)

    def fingerprints(self) -> dict:
        return {
            f"{domain}/{split}": getattr(dataset, "_fingerprint", None)
            for (domain, split, images), dataset in self._datasets.items()
            if images is False
        }


def select_rows(data: RunData, settings: dict[str, Setting], config: dict) -> dict[tuple, list[dict]]:
    """The truncated rows per (domain, num_actions), by the official selection rule."""
    return {key: [row for _, row in pairs] for key, pairs in select_source_rows(data, settings, config).items()}


def select_source_rows(data: RunData, settings: dict[str, Setting], config: dict) -> dict[tuple, list[tuple[int, dict]]]:
    """(source row, truncated row) pairs per (domain, num_actions), by the official selection rule."""
    from data_gen.schema import select_prefix_rows

    selections = {}
    for setting in settings.values():
        key = (setting.domain, setting.num_actions)
        if key in selections:
            continue
        rows = data.dataset(setting.domain, config["split"], False)
        try:
            selections[key] = select_prefix_rows(rows, setting.num_actions, config["limit"])
        except ValueError as error:
            raise EvaluationError(f"{setting.domain} {config['split']} split: {one_line(error)}") from None
    return selections


def few_shot_rows(data: RunData, domain: str, num_actions: int, seed: int) -> list[tuple[int, dict]]:
    """FEW_SHOT_COUNT (train row, truncated row) pairs drawn at random (seeded, the same for every test example)."""
    from data_gen.schema import truncate_row

    train = data.dataset(domain, "train", False)
    order = list(range(len(train)))
    random.Random(f"{seed}:{domain}:{num_actions}").shuffle(order)
    chosen = []
    for position in order:
        row = train[position]
        if len(row["actions"]) >= num_actions:
            chosen.append((position, truncate_row(row, num_actions)))
        if len(chosen) == FEW_SHOT_COUNT:
            return chosen
    raise EvaluationError(f"the {domain} train split has fewer than {FEW_SHOT_COUNT} rows with {num_actions} actions")


def manifest(pairs: list[tuple[int, dict]]) -> list[dict]:
    """selection.json's record per selected row: its id, its row number in the split, and the SHA-256 of the JSON
    of [initial_state, action prefix] (data_gen.schema.prefix_fingerprint), so two runs can be shown to score
    the same rows."""
    from data_gen.schema import prefix_fingerprint

    return [{"example_id": str(row["example_id"]), "source_row": position,
             "fingerprint": prefix_fingerprint(row["initial_state"], row["actions"])} for position, row in pairs]


def prompt_summary(prompt: dict) -> str:
    """The last user turn as text, images shown as <image>; earlier (few-shot) turns are only counted."""
    messages = prompt["prompt"]
    last = messages[-1]
    content = last["content"]
    if isinstance(content, str):
        text = content
    else:
        text = "".join(part["text"] if part.get("type") == "text" else "<image>" for part in content)
    if len(messages) > 1:
        text = f"[{len(messages) - 1} earlier turns]\n" + text
    return text


class SettingRun:
    """Generates the missing responses of one setting and appends them to its store."""

    def __init__(self, key, setting: Setting, rows, store, backend, data: RunData, config: dict, few_shot):
        self.key, self.setting, self.rows, self.store = key, setting, rows, store
        self.backend, self.data, self.config, self.few_shot = backend, data, config, few_shot
        self.perceived: dict[str, object] = {}  # image digest -> perception response (or the error)
        self.max_new_tokens = setting.max_new_tokens or config.get("max_new_tokens") or DEFAULT_MAX_NEW_TOKENS

    def run(self) -> int:
        """Generate the examples without a finished response; one progress bar for the setting, named by its key."""
        from tqdm.auto import tqdm

        finished = self.store.finished()
        pending = [i for i in range(len(self.rows)) if i not in finished]
        chunk = getattr(self.backend, "chunk_size", 64)
        with tqdm(total=len(pending), desc=self.key, unit="ex",
                  disable=not self.config.get("progress", True)) as self.bar:
            for start in range(0, len(pending), chunk):
                self._run_chunk(pending[start : start + chunk])
        return len(pending)

    def _base_record(self, index: int, row: dict) -> dict:
        return {
            "index": index,
            "example_id": str(row["example_id"]),
            "target": row["final_state"],
            "initial_state": row["initial_state"],
            "actions": list(row["actions"]),
        }

    def _mask(self, row: dict) -> list[bool]:
        from data_gen.prompts import image_mask

        setting = self.setting
        return image_mask(str(row["example_id"]), len(row["actions"]), setting.modality, setting.image_fraction)

    def _run_chunk(self, indices: list[int]) -> None:
        from data_gen.prompts import build_prompt

        setting = self.setting
        rows = {i: self.rows[i] for i in indices}
        if setting.uses_images:
            rows = {i: self.data.with_images(row, setting.domain, self.config["split"]) for i, row in rows.items()}
        extras: dict[int, dict] = {i: {} for i in indices}
        if setting.cascaded:
            failed = self._perceive(rows, extras)
            if failed:
                self.store.append([dict(self._base_record(i, rows[i]), finished=False, error=failed[i]) for i in failed])
                self.bar.update(len(failed))
                indices = [i for i in indices if i not in failed]
        prompts = []
        for i in indices:
            row = rows[i]
            if setting.cascaded:
                row = dict(row, actions=extras[i]["cascaded_actions"])
                row.pop("image_actions", None)
            prompts.append(
                build_prompt(
                    row,
                    setting.domain,
                    style=setting.style,
                    modality=setting.modality,
                    image_fraction=setting.image_fraction,
                    few_shot_rows=self.few_shot,
                )
            )
        summaries = [prompt_summary(prompt) for prompt in prompts]
        image_counts = [len(prompt.get("images") or []) for prompt in prompts]

        def save(batch: list[int], texts: list, truncated: list | None = None) -> None:
            from rewards.scoring import score_example

            records = []
            for j, text, cut in zip(batch, texts, truncated or [None] * len(batch)):
                i = indices[j]
                record = self._base_record(i, rows[i])
                record.update(prompt=summaries[j], num_images=image_counts[j], **extras[i])
                if isinstance(text, Exception):
                    record.update(finished=False, error=one_line(text))
                else:
                    scores = score_example(setting.domain, text, rows[i]["final_state"], rows[i]["initial_state"])
                    # truncated: the token limit cut the response (None: the backend cannot tell)
                    record.update(response=text, scores=scores, finished=True,
                                  truncated=None if cut is None else bool(cut))
                records.append(record)
            self.store.append(records)
            self.bar.update(len(records))

        self.backend.generate(prompts, max_new_tokens=self.max_new_tokens, on_batch=save, progress=False)

    def _perceive(self, rows: dict[int, dict], extras: dict[int, dict]) -> dict[int, str]:
        """Read every image action back as text; returns {index: error} for rows whose perception failed."""
        from data_gen.prompts import build_perception_prompt

        domain = self.setting.domain
        masks = {i: self._mask(row) for i, row in rows.items()}
        wanted: dict[str, object] = {}
        for i, row in rows.items():
            for position, as_image in enumerate(masks[i]):
                if as_image:
                    image = row["image_actions"][position]
                    digest = image_digest(image)
                    if digest not in self.perceived:
                        wanted.setdefault(digest, image)
        if wanted:
            digests = list(wanted)
            prompts = [build_perception_prompt(domain, wanted[d]) for d in digests]
            limit = min(PERCEPTION_MAX_NEW_TOKENS, self.max_new_tokens)
            self.bar.set_postfix_str("reading the action images")
            answers = self.backend.generate(prompts, max_new_tokens=limit, progress=False)
            self.bar.set_postfix_str("")
            self.perceived.update(zip(digests, answers))
        failed = {}
        for i, row in rows.items():
            actions, items = list(row["actions"]), []
            for position, as_image in enumerate(masks[i]):
                if not as_image:
                    continue
                answer = self.perceived[image_digest(row["image_actions"][position])]
                if isinstance(answer, Exception):
                    failed[i] = f"perception request failed: {one_line(answer)}"
                    break
                parsed = parse_perceived_action(domain, answer)
                actions[position] = parsed if parsed is not None else fallback_action_text(answer)
                items.append(
                    {
                        "position": position,
                        "action": row["actions"][position],
                        "response": answer,
                        "perceived": parsed,
                        "correct": parsed == row["actions"][position],
                    }
                )
            extras[i] = {"cascaded_actions": actions, "perception": items}
        if failed:  # failed requests are asked again with the next chunk or run
            self.perceived = {d: a for d, a in self.perceived.items() if not isinstance(a, Exception)}
        return failed


def baselines_for(setting: Setting, records: list[dict]) -> dict:
    from rewards.baselines import game_start_baseline, random_baseline

    rows = [{"initial_state": r["initial_state"], "final_state": r["target"]} for r in records]
    if setting.domain == "chess":
        return {"game_start": game_start_baseline(rows)}
    return {"random": {"accuracy": random_baseline("shell", [row["final_state"] for row in rows])}}


def summarize(settings: dict[str, Setting], stores: dict[str, ResponseStore]) -> dict:
    from rewards.scoring import aggregate

    summary, baselines = {}, {}
    for key, setting in settings.items():
        records = [record for _, record in sorted(stores[key].records.items())]
        done = [record for record in records if record.get("finished")]
        entry = aggregate(setting.domain, [record["scores"] for record in done])
        entry["truncated"] = sum(bool(record.get("truncated")) for record in done)  # cut by the token limit
        entry["errors"] = len(records) - len(done)  # failed requests (retried by --resume)
        if setting.cascaded:
            entry.update(perception_summary(done))
        summary[key] = entry
        baselines[key] = baselines_for(setting, records)
    summary["baselines"] = baselines
    return summary


def write_outputs(out_dir: Path, config: dict, settings, stores) -> dict:
    from evaluation.plots import write_plots
    from evaluation.report import write_report

    summary = summarize(settings, stores)
    write_json(Path(out_dir) / "summary.json", summary)
    write_report(out_dir, config, summary)
    write_plots(out_dir, config, summary)
    return summary


def _check_existing(out_dir: Path, config: dict, resume: bool) -> None:
    if out_dir.exists() and not out_dir.is_dir():
        raise EvaluationError(f"--output-dir {out_dir} is a file, not a folder: choose a folder for the run")
    saved_path = out_dir / "config.json"
    has_run = saved_path.exists() or (out_dir / "responses").exists()
    if has_run and not resume:
        raise EvaluationError(f"{out_dir} already holds a run; pass --resume to continue it or choose another --output")
    if resume and saved_path.exists():
        saved = read_json(saved_path)
        changed = [key for key in IDENTITY_KEYS if saved.get(key) != config.get(key)]
        if changed:
            raise EvaluationError(
                f"{out_dir} holds a run with different {', '.join(changed)}; use the same flags to resume"
            )


def run(config: dict, *, resume: bool = False, backend=None) -> dict:
    """Run every setting of `config` (see cli.build_config) into config["output"]; returns the summary."""
    from common.run_info import write_run_info

    out_dir = Path(config["output"])
    settings = settings_from_config(config)
    _check_existing(out_dir, config, resume)
    stores = stores_for(out_dir, settings)
    load_stores(stores)

    data = RunData(config)
    selections = select_source_rows(data, settings, config)
    selection = {key: manifest(selections[(s.domain, s.num_actions)]) for key, s in settings.items()}
    few_shot = {}
    for setting in settings.values():
        if setting.style == "few-shot":
            few_shot[(setting.domain, setting.num_actions)] = few_shot_rows(
                data, setting.domain, setting.num_actions, config["few_shot_seed"]
            )
    selection_doc = {
        "settings": selection,
        "few_shot": {f"{d}@{n}": manifest(pairs) for (d, n), pairs in few_shot.items()},  # rows of the train split
    }
    saved_selection = out_dir / "selection.json"
    if resume and saved_selection.exists() and read_json(saved_selection) != selection_doc:
        raise EvaluationError(f"{out_dir}: the data now selects other examples than the saved selection.json")
    for key, store in stores.items():
        for index, record in store.records.items():
            if index >= len(selection[key]) or record["example_id"] != selection[key][index]["example_id"]:
                raise EvaluationError(f"{store.path}: example {record['example_id']!r} is not in this run's selection")

    if backend is None:
        from evaluation.backends import build_backend

        try:
            backend = build_backend(config)
        except Exception as error:
            raise EvaluationError(f"cannot load model {config['model']!r}: {one_line(error)}") from None

    out_dir.mkdir(parents=True, exist_ok=True)
    for store in stores.values():
        store.repair()
    write_json(out_dir / "config.json", config)
    write_json(saved_selection, selection_doc)
    write_run_info(out_dir, config, dataset={name: fp for name, fp in data.fingerprints().items()})

    for key, setting in settings.items():
        rows = [row for _, row in selections[(setting.domain, setting.num_actions)]]
        few = [row for _, row in few_shot.get((setting.domain, setting.num_actions), [])] or None
        try:
            SettingRun(key, setting, rows, stores[key], backend, data, config, few).run()
        except RequestRejected as error:  # answers saved so far stay; --resume goes on from them
            raise EvaluationError(str(error) if isinstance(error, AuthRejected) else f"{key}: {error}") from None
    return write_outputs(out_dir, config, settings, stores)


def rescore(out_dir: Path) -> dict:
    """Score the saved responses again (e.g. after a parser change) and rewrite the outputs; no model needed."""
    from rewards.scoring import score_example

    out_dir = Path(out_dir)
    if not (out_dir / "config.json").exists():
        raise EvaluationError(f"{out_dir} is not a run folder (no config.json)")
    config = read_json(out_dir / "config.json")
    settings = settings_from_config(config)
    stores = stores_for(out_dir, settings)
    load_stores(stores)
    for key, setting in settings.items():
        store = stores[key]
        records = []
        for _, record in sorted(store.records.items()):
            if record.get("finished"):
                record = dict(record)
                record["scores"] = score_example(
                    setting.domain, record["response"], record["target"], record["initial_state"]
                )
            records.append(record)
        if store.path.exists():
            store.rewrite(records)
    return write_outputs(out_dir, config, settings, stores)


def report(out_dir: Path) -> None:
    from evaluation.plots import write_plots
    from evaluation.report import write_report

    out_dir = Path(out_dir)
    for name in ("config.json", "summary.json"):
        if not (out_dir / name).exists():
            raise EvaluationError(f"{out_dir} has no {name}; run or rescore it first")
    config, summary = read_json(out_dir / "config.json"), read_json(out_dir / "summary.json")
    write_report(out_dir, config, summary)
    write_plots(out_dir, config, summary)
