"""The SFT sampling bench: it times three batch orders of a mixed warm-up, and refuses what it cannot use."""

import importlib

import pytest
import yaml

from tests.bench_stage import run_bench, write_stage


@pytest.fixture(scope="module")
def bench():
    return importlib.import_module("bench.sft_sampling_bench")


def test_a_missing_or_single_modality_stage_is_refused_in_one_line(bench, monkeypatch, tmp_path):
    with pytest.raises(SystemExit, match=r"^error: .* not found: run the recipe's pipeline first"):
        run_bench(bench, monkeypatch, "--stage-config", str(tmp_path / "sft.yaml"))
    (tmp_path / "sft.yaml").write_text(yaml.safe_dump({"domain": "chess", "modality": "text"}))
    with pytest.raises(SystemExit, match=r"^error: .* trains on one modality \(text\)"):
        run_bench(bench, monkeypatch, "--stage-config", str(tmp_path / "sft.yaml"))
    (tmp_path / "sft.yaml").write_text(yaml.safe_dump({"domain": "chess", "modality": "mixed", "mix_per": "action"}))
    with pytest.raises(SystemExit, match=r"^error: .* mixes per action \(action\)"):
        run_bench(bench, monkeypatch, "--stage-config", str(tmp_path / "sft.yaml"))


def test_it_times_whole_mega_batches_of_the_length_grouped_sampler(bench):
    from transformers.trainer_pt_utils import get_length_grouped_indices

    lengths = [100] * 1250 + [300] * 1250
    order = get_length_grouped_indices(lengths, 32)
    size = bench.mega_batch(2500, 32) * 32
    assert bench.mega_batch(2500, 32) == 19 and bench.mega_batch(10, 32) == 1
    for start in range(0, len(order) - size, size):  # each mega-batch sorted long to short, the next one again
        chunk = [lengths[i] for i in order[start:start + size]]
        assert chunk == sorted(chunk, reverse=True) or start == 0


@pytest.mark.slow
def test_it_prints_the_three_batch_orders_and_their_ratios(bench, monkeypatch, capsys, tiny_gemma3_dir,
                                                           shell_dataset_dir, tmp_path):
    path = write_stage(tmp_path, tiny_gemma3_dir, shell_dataset_dir, num_actions=4, num_demonstrations=36,
                       modality="mixed", image_fraction=0.5, mix_per="trajectory")
    assert run_bench(bench, monkeypatch, "--stage-config", str(path), "--rounds", "1", "--num-threads", "1") == 0
    out = capsys.readouterr().out
    assert ": 8 steps x 1 rounds" in out  # two mega-batches of min(36 // (2 * 4), 50) = 4 batches
    lines = [line for line in out.splitlines() if "s/step (best round), shuffled / this: " in line]
    assert [line.split(":")[0].strip() for line in lines] == list(bench.VARIANTS)
    assert lines[0].endswith("1.00x") and all(line.endswith("x") for line in lines)
