"""GRPO prompt datasets: training prompts in the configured style, the callback's fixed validation subset in
the benchmark's chain-of-thought prompt."""

from data_gen.loader import load_split
from data_gen.prompts import build_prompt
from data_gen.schema import select_prefixes
from grpo.config import ScriptArguments
from grpo.data import build_eval_source, build_train_dataset


def _texts(prompt):
    return [part.get("text") for message in prompt for part in message["content"]]


def test_evaluation_uses_validation_rows_and_the_chain_of_thought_prompt(shell_dataset_dir):
    args = ScriptArguments(domain="shell", num_actions=4, num_train_trajectories=3, dataset_path=str(shell_dataset_dir),
                           prompt_style="zero-shot", eval_num_examples=3, eval_modalities=["text", "mixed"])
    source = build_eval_source(args)
    validation = select_prefixes(load_split("shell", str(shell_dataset_dir), "validation", images=False), 4, 3)
    assert [row["example_id"] for row in source.rows] == [row["example_id"] for row in validation]
    for i, row in enumerate(validation):
        assert _texts(source.prompt_for(i, "text")["prompt"]) == _texts(
            build_prompt(row, "shell", style="chain-of-thought")["prompt"])
    mixed = source.prompt_for(0, "mixed", 0.5)
    assert len(mixed["images"]) == sum(part["type"] == "image" for part in mixed["prompt"][0]["content"])

    train, _ = build_train_dataset(args)
    first = select_prefixes(load_split("shell", str(shell_dataset_dir), "train", images=False), 4, 1)[0]
    assert _texts(train[0]["prompt"]) == _texts(build_prompt(first, "shell", style="zero-shot")["prompt"])
    assert train[0]["final_state"] == first["final_state"] and "images" not in train.column_names
