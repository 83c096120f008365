import json

import chess
import datasets
import pytest

from data_gen import generate as generate_module
from data_gen.chess_games import per_square_agreement
from data_gen.errors import DataGenError
from data_gen.generate import generate_dataset
from data_gen.loader import load_dataset_dict, load_split, read_metadata
from data_gen.schema import COLUMNS, SPLITS
from data_gen.verify import verify_dataset


def _keys(ds):
    ds = ds.with_format(None)
    return {(r["initial_state"], tuple(r["actions"])) for r in ds.select_columns(["initial_state", "actions"])}


@pytest.mark.parametrize("fixture", ["shell_dataset_dir", "chess_dataset_dir"])
def test_rows_follow_the_schema_and_replay(fixture, request):
    path = request.getfixturevalue(fixture)
    domain = read_metadata(path)["domain"]
    splits = load_dataset_dict(path)
    assert {s: len(ds) for s, ds in splits.items()} == {"train": 40, "validation": 10, "test": 20}
    row = splits["test"][0]
    assert tuple(row) == COLUMNS
    assert len(row["actions"]) == 10 and len(row["image_actions"]) == 10 and len(row["states"]) == 11
    assert row["final_state"] == row["states"][-1] and row["initial_state"] == row["states"][0]
    assert row["image_actions"][0].size == (112, 112)
    if domain == "shell":
        assert all(isinstance(s, int) and s in (1, 2, 3) for s in row["states"])
        assert all(a in ("1 swap 2", "1 swap 3", "2 swap 3") for a in row["actions"])
    else:
        assert row["initial_state"] == chess.STARTING_FEN
        board = chess.Board(row["initial_state"])
        for uci, state in zip(row["actions"], row["states"][1:]):
            board.push_uci(uci)
            assert board.fen() == state
    assert verify_dataset(str(path))["rows"] == {"train": 40, "validation": 10, "test": 20}


@pytest.mark.parametrize("fixture", ["shell_dataset_dir", "chess_dataset_dir"])
def test_splits_are_disjoint_and_duplicate_free(fixture, request):
    splits = load_dataset_dict(request.getfixturevalue(fixture), images=False)
    keys = {s: _keys(splits[s]) for s in SPLITS}
    assert all(len(keys[s]) == len(splits[s]) for s in SPLITS)
    assert not (keys["train"] & keys["validation"] or keys["train"] & keys["test"] or keys["validation"] & keys["test"])
    ids = [i for s in SPLITS for i in splits[s]["example_id"]]
    assert len(set(ids)) == len(ids)


@pytest.mark.parametrize("domain", ["shell", "chess"])
def test_same_arguments_give_the_same_hash_whatever_the_workers(domain, tmp_path):
    args = dict(train=30, validation=5, test=5, num_actions=4, seed=7)
    one = generate_dataset(domain, tmp_path / "one", num_proc=1, **args)
    two = generate_dataset(domain, tmp_path / "two", num_proc=2, **args)
    other = generate_dataset(domain, tmp_path / "other", num_proc=1, **{**args, "seed": 8})
    assert one["content_hash"] == two["content_hash"] != other["content_hash"]
    from data_gen.content_hash import dataset_content_hash

    assert dataset_content_hash(datasets.load_from_disk(str(tmp_path / "two"))) == one["content_hash"]


def test_lazy_images_equal_embedded_images_byte_for_byte(tmp_path):
    for domain in ("chess", "shell"):
        args = dict(train=3, validation=1, test=2, num_actions=3, seed=1, image_size=96, num_proc=1)
        lazy = generate_dataset(domain, tmp_path / f"{domain}-lazy", images="lazy", **args)
        embed = generate_dataset(domain, tmp_path / f"{domain}-embed", images="embed", **args)
        assert lazy["content_hash"] != embed["content_hash"]  # embed stores the image bytes
        assert "image_actions" not in datasets.load_from_disk(str(tmp_path / f"{domain}-lazy"))["test"].column_names
        assert read_metadata(tmp_path / f"{domain}-lazy")["images"] == "lazy"
        a = load_split(domain, str(tmp_path / f"{domain}-lazy"), split="test")
        b = load_split(domain, str(tmp_path / f"{domain}-embed"), split="test")
        for ra, rb in zip(a, b):
            assert ra["actions"] == rb["actions"]
            for ia, ib in zip(ra["image_actions"], rb["image_actions"]):
                assert ia.mode == ib.mode == "RGB" and ia.size == ib.size == (96, 96)
                assert ia.tobytes() == ib.tobytes()
        text_only = load_split(domain, str(tmp_path / f"{domain}-embed"), split="test", images=False)
        assert "image_actions" not in text_only[0]
        bigger = load_split(domain, str(tmp_path / f"{domain}-lazy"), split="test", image_size=128)
        assert bigger[0]["image_actions"][0].size == (128, 128)


def test_lazy_images_survive_map_and_select(chess_dataset_dir):
    ds = load_split("chess", str(chess_dataset_dir), split="train")
    picked = ds.select([3, 1])
    assert picked[0]["example_id"] == ds[3]["example_id"] and len(picked[0]["image_actions"]) == 10
    mapped = ds.select(range(4)).map(lambda r: {"n_images": len(r["image_actions"])})
    assert mapped["n_images"][:] == [10, 10, 10, 10]


def test_game_start_baseline_of_builtin_games_is_realistic(tmp_path):
    summary = generate_dataset("chess", tmp_path / "c", train=0, validation=0, test=300, num_actions=10, num_proc=1)
    baseline = summary["baseline_test"]["game_start_per_square"]
    assert 0.72 < baseline < 0.78  # the published MET-Bench test split: 74.9%
    ds = load_split("chess", str(tmp_path / "c"), images=False)
    scores = [per_square_agreement(r["initial_state"], r["final_state"]) for r in ds]
    assert sum(scores) / len(scores) == pytest.approx(baseline)


def test_random_start_ply_starts_mid_game(tmp_path):
    generate_dataset("chess", tmp_path / "c", train=20, validation=0, test=0, num_actions=5, start_ply="random",
                     num_proc=1)
    ds = load_split("chess", str(tmp_path / "c"), split="train", images=False)
    starts = [r["initial_state"] for r in ds]
    assert sum(s != chess.STARTING_FEN for s in starts) >= 15
    assert verify_dataset(str(tmp_path / "c"), images=False)["rows"]["train"] == 20


def test_impossible_sizes_fail_before_writing(tmp_path):
    with pytest.raises(DataGenError, match="only 9 exist"):
        generate_dataset("shell", tmp_path / "s", num_actions=1)
    assert not tmp_path.joinpath("s").exists()
    # all 27 two-action shell trajectories can be had, split three ways
    summary = generate_dataset("shell", tmp_path / "s", train=20, validation=4, test=3, num_actions=2, num_proc=1)
    assert sum(summary["rows"].values()) == 27


def test_failed_write_leaves_nothing_at_the_target(tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(generate_module.datasets.DatasetDict, "save_to_disk", broken)
    with pytest.raises(OSError):
        generate_dataset("shell", tmp_path / "s", train=5, validation=1, test=1, num_proc=1)
    assert list(tmp_path.iterdir()) == []


def test_existing_output_needs_overwrite(tmp_path):
    generate_dataset("shell", tmp_path / "s", train=5, validation=1, test=1, num_proc=1)
    with pytest.raises(DataGenError, match="already exists"):
        generate_dataset("shell", tmp_path / "s", train=5, validation=1, test=1, num_proc=1)
    summary = generate_dataset("shell", tmp_path / "s", train=6, validation=1, test=1, num_proc=1, overwrite=True)
    assert summary["rows"]["train"] == 6 and sorted(p.name for p in tmp_path.iterdir()) == ["s"]
    assert json.loads((tmp_path / "s" / "data_gen.json").read_text())["rows"]["train"] == 6


def test_verify_catches_a_wrong_state(tmp_path):
    generate_dataset("shell", tmp_path / "s", train=3, validation=1, test=1, num_proc=1)
    ds = datasets.load_from_disk(str(tmp_path / "s"))
    bad = ds["train"].map(lambda r, i: {"states": [r["states"][0], r["states"][1] % 3 + 1] + r["states"][2:]}
                          if i == 1 else {}, with_indices=True)
    datasets.DatasetDict({"train": bad, "validation": ds["validation"], "test": ds["test"]}).save_to_disk(str(tmp_path / "b"))
    with pytest.raises(DataGenError, match="shell-train-000001"):
        verify_dataset(str(tmp_path / "b"), domain="shell")


def test_missing_parent_folders_are_made_and_a_file_in_the_way_is_refused(tmp_path):
    summary = generate_dataset("shell", tmp_path / "a" / "b" / "s", train=5, validation=1, test=1, num_proc=1)
    assert summary["rows"]["train"] == 5 and (tmp_path / "a" / "b" / "s" / "data_gen.json").is_file()
    (tmp_path / "file").write_text("x")
    with pytest.raises(DataGenError, match="is a file, not a folder"):
        generate_dataset("shell", tmp_path / "file" / "s", train=5, validation=1, test=1, num_proc=1)
    assert (tmp_path / "file").read_text() == "x"
