import datasets
import pytest

from data_gen.errors import DataGenError
from data_gen.generate import generate_dataset
from data_gen.loader import load_split
from data_gen.official import HUB_IDS, REVISIONS
from data_gen.schema import select_prefixes
from data_gen.verify import verify_dataset


@pytest.fixture(scope="module")
def official_like(tmp_path_factory):
    """A local folder laid out like the hub repositories: config `full`, parquet per split, embedded images."""
    root = tmp_path_factory.mktemp("official")
    built = {}
    for domain in ("shell", "chess"):
        src = root / f"{domain}-src"
        generate_dataset(domain, src, train=4, validation=2, test=6, num_actions=12, images="embed",
                         image_size=64, seed=5, num_proc=1)
        repo = root / f"MET-Bench-{domain}"
        (repo / "full").mkdir(parents=True)
        lines = ["---", "configs:", "- config_name: full", "  data_files:"]
        for split, ds in datasets.load_from_disk(str(src)).items():
            ds.to_parquet(str(repo / "full" / f"{split}-00000-of-00001.parquet"))
            lines += [f"  - split: {split}", f"    path: full/{split}-*.parquet"]
        (repo / "README.md").write_text("\n".join(lines + ["---", ""]))
        built[domain] = repo
    return built


@pytest.mark.parametrize("domain", ["shell", "chess"])
def test_loads_a_hub_layout_through_load_dataset(official_like, domain, tmp_path, monkeypatch):
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(tmp_path / "cache"))
    ds = load_split(domain, path=str(official_like[domain]), split="test")
    row = ds[0]
    assert list(row) == ["example_id", "initial_state", "actions", "image_actions", "states", "final_state"]
    assert len(row["actions"]) == 12 and row["image_actions"][0].size == (64, 64)
    picked = select_prefixes(load_split(domain, path=str(official_like[domain]), images=False), 10, limit=6)
    assert all(len(r["actions"]) == 10 and r["final_state"] == r["states"][10] for r in picked)
    assert verify_dataset(str(official_like[domain]), domain=domain)["rows"]["test"] == 6


def test_hub_ids_and_pinned_revisions():
    assert HUB_IDS == {"chess": "vanyacohen/MET-Bench-Chess", "shell": "vanyacohen/MET-Bench-Shell"}
    assert REVISIONS["chess"].startswith("904aa580") and REVISIONS["shell"].startswith("69dc45b9")


def test_offline_without_cache_is_one_clear_error(tmp_path, monkeypatch):
    import huggingface_hub.constants

    for module in (datasets.config, huggingface_hub.constants):  # offline, with empty caches
        monkeypatch.setattr(module, "HF_HUB_OFFLINE", True)
        monkeypatch.setattr(module, "HF_HUB_CACHE", str(tmp_path / "hub"), raising=False)
    monkeypatch.setattr(datasets.config, "HF_DATASETS_CACHE", str(tmp_path / "datasets"))
    with pytest.raises(DataGenError) as error:
        load_split("shell")
    lines = str(error.value).splitlines()
    assert len(lines) == 1 and "vanyacohen/MET-Bench-Shell@69dc45b9" in lines[0] and "HF_HUB_OFFLINE" in lines[0]


def test_unknown_domain_and_missing_path_are_clear_errors(tmp_path):
    with pytest.raises(DataGenError, match="unknown domain"):
        load_split("minecraft")
    with pytest.raises(DataGenError, match="not found"):
        load_split("shell", path=str(tmp_path / "nope"))
