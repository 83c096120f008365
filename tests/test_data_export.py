"""`python -m data_gen export`: the hub layout, read back by our loader and by datasets' parquet builder."""

import datasets
import pytest

from data_gen.cli import main
from data_gen.export import PNG_SIGNATURE, export_dataset
from data_gen.generate import generate_dataset
from data_gen.loader import load_split
from data_gen.schema import COLUMNS, TEXT_COLUMNS


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    root = tmp_path_factory.mktemp("export-src")
    built = {}
    for domain, mode in (("shell", "lazy"), ("chess", "embed")):
        built[mode] = root / f"{domain}-{mode}"
        generate_dataset(domain, built[mode], train=7, validation=0, test=10, num_actions=4, seed=2, images=mode,
                         image_size=64, num_proc=1)
    return built


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(tmp_path / "cache"))


def _rows(ds):
    return [{c: row[c] for c in TEXT_COLUMNS} for row in ds.with_format(None).select_columns(list(TEXT_COLUMNS))]


@pytest.mark.parametrize("mode,domain", [("lazy", "shell"), ("embed", "chess")])
def test_export_writes_the_hub_layout_that_both_loaders_read(sources, tmp_path, capsys, mode, domain):
    out = tmp_path / "hub"
    assert main(["export", str(sources[mode]), "--out", str(out)]) == 0
    assert "in the hub layout (config full)" in capsys.readouterr().out
    # the empty validation split is left out: datasets cannot load a split without rows from parquet
    assert sorted(p.name for p in (out / "full").iterdir()) == ["test-00000-of-00001.parquet",
                                                                "train-00000-of-00001.parquet"]
    assert "config_name: full" in (out / "README.md").read_text() and not list(tmp_path.glob(".hub.*"))

    for split, count in (("train", 7), ("test", 10)):
        ours = load_split(domain, path=str(out), split=split)  # our loader, through the official path
        source = load_split(domain, path=str(sources[mode]), split=split)
        assert len(ours) == count and list(ours.features) == list(COLUMNS)
        assert _rows(ours) == _rows(source)
        for mine, theirs in zip(ours.select(range(min(count, 3))), source.select(range(min(count, 3)))):
            assert [a.tobytes() for a in mine["image_actions"]] == [b.tobytes() for b in theirs["image_actions"]]

    plain = datasets.load_dataset("parquet", data_files={"test": str(out / "full" / "test-*.parquet")}, split="test")
    assert plain.features["image_actions"] == datasets.List(datasets.Image())
    stored = plain.cast_column("image_actions", datasets.List(datasets.Image(decode=False)))
    assert all(image["bytes"].startswith(PNG_SIGNATURE) for row in stored for image in row["image_actions"])
    if mode == "embed":  # stored images are copied byte for byte
        raw = datasets.load_from_disk(str(sources[mode]))["test"].cast_column(
            "image_actions", datasets.List(datasets.Image(decode=False)))
        assert [[i["bytes"] for i in r["image_actions"]] for r in raw] == [
            [i["bytes"] for i in r["image_actions"]] for r in stored]


def test_shards_keep_the_row_order_and_the_result_verifies(sources, tmp_path, capsys):
    out = tmp_path / "sharded"
    summary = export_dataset(sources["lazy"], out, rows_per_shard=3)
    assert summary["shards"]["test"] == [f"test-{i:05d}-of-00004.parquet" for i in range(4)]
    assert _rows(load_split("shell", path=str(out), split="test")) == _rows(
        load_split("shell", path=str(sources["lazy"]), split="test"))
    assert main(["verify", str(out), "--domain", "shell"]) == 0
    assert "test: 10 rows ok" in capsys.readouterr().out


def test_bad_exports_are_one_error_line_and_write_nothing(sources, tmp_path, capsys):
    out = tmp_path / "taken"
    out.mkdir()
    cases = [
        (["export", str(tmp_path / "missing"), "--out", str(tmp_path / "x")], "is not a dataset folder written by data_gen"),
        (["export", str(sources["lazy"]), "--out", str(out)], "already exists (pass --overwrite"),
        (["export", str(sources["lazy"]), "--out", str(sources["lazy"] / "inside")], "must lie outside"),
        (["export", str(sources["lazy"]), "--out", str(tmp_path / "y"), "--rows-per-shard", "0"], "--rows-per-shard"),
        (["export", str(sources["lazy"])], "the following arguments are required: --out"),
    ]
    for argv, message in cases:
        with pytest.raises(SystemExit) as exit_info:
            raise SystemExit(main(argv))
        assert exit_info.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and message in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == ["taken"] and not list(out.iterdir())
    assert not (sources["lazy"] / "inside").exists()
    export_dataset(sources["lazy"], out, overwrite=True)
    assert (out / "full" / "test-00000-of-00001.parquet").is_file()
