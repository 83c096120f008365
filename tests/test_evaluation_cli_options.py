"""The evaluation command: the hf backend's --revision and --trust-remote-code (as the training scripts have them),
and one progress bar per setting, named by the setting's key."""

import pytest

from evaluation import backends
from evaluation.cli import build_config, build_parser, main


def _config(*flags):
    return build_config(build_parser().parse_args(["run", "--model", "org/model", "--output-dir", "out", *flags]))


def test_revision_and_remote_code_reach_the_model_loader(monkeypatch):
    import models.loading

    calls = []

    class Loaded:
        device = __import__("torch").device("cpu")

    monkeypatch.setattr(models.loading, "load_model_and_processor",
                        lambda name, **kwargs: calls.append((name, kwargs)) or (Loaded(), object()))
    backends.build_backend(_config("--revision", "abc123", "--trust-remote-code"))
    backends.build_backend(_config())
    assert calls[0] == ("org/model", {"dtype": "auto", "revision": "abc123", "trust_remote_code": True})
    assert calls[1] == ("org/model", {"dtype": "auto", "revision": None, "trust_remote_code": False})


@pytest.mark.parametrize("flag", [["--revision", "v1"], ["--trust-remote-code"]])
def test_they_are_refused_for_a_served_model(flag, capsys):
    assert main(["run", "--model", "m", "--output-dir", "out", "--backend", "openai", *flag]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"error: {flag[0]} applies to the hf backend (the server loads the model itself)"]


def test_a_run_shows_one_bar_per_setting_named_by_it(tmp_path, monkeypatch, tiny_gemma3_dir, shell_dataset_dir):
    import tqdm.auto
    from transformers import AutoModelForImageTextToText, AutoProcessor

    bars = []

    class Recording(tqdm.auto.tqdm):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **{**kwargs, "disable": True})
            self.record = {"desc": kwargs.get("desc"), "total": kwargs.get("total"),
                           "shown": not kwargs.get("disable"), "done": 0}
            bars.append(self.record)

        def update(self, n=1):
            self.record["done"] += n

    backend = backends.HFBackend(AutoModelForImageTextToText.from_pretrained(tiny_gemma3_dir),
                                 AutoProcessor.from_pretrained(tiny_gemma3_dir), batch_size=2)
    backend.chunk_size = 2  # several chunks per setting
    monkeypatch.setattr(backends, "build_backend", lambda config: backend)
    import inference.generate

    monkeypatch.setattr(tqdm.auto, "tqdm", Recording)
    monkeypatch.setattr(inference.generate, "tqdm", Recording)
    assert main(["run", "--model", "tiny", "--output-dir", str(tmp_path / "run"), "--data", str(shell_dataset_dir),
                 "--domains", "shell", "--modalities", "text", "image", "--limit", "5", "--num-actions", "2",
                 "--max-new-tokens", "4"]) == 0
    shown = [bar for bar in bars if bar["shown"]]
    assert [(bar["desc"], bar["total"]) for bar in shown] == [("shell-text", 5), ("shell-image", 5)]
    assert all(bar["done"] == 5 for bar in shown)
