import huggingface_hub.constants
import pytest
import torch

from models.errors import ModelNotAvailableError
from models.loading import DEFAULT_MODEL, load_model_and_processor


@pytest.fixture
def offline(monkeypatch, tmp_path):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf-home"))
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)


def test_default_model_is_the_papers_gemma():
    assert DEFAULT_MODEL == "google/gemma-3-4b-it"


def test_missing_hub_model_offline_says_the_way_out_in_one_line(offline):
    with pytest.raises(ModelNotAvailableError) as info:
        load_model_and_processor("nobody-here/no-such-vlm")
    message = str(info.value)
    assert "\n" not in message
    assert "no-such-vlm" in message and "local path" in message and "HF_HUB_OFFLINE" in message
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_folder_without_a_model_is_reported_as_such(offline, tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ModelNotAvailableError, match="not a loadable model folder"):
        load_model_and_processor(str(tmp_path / "empty"))


def test_dtype_option(tiny_gemma3_dir):
    model, _ = load_model_and_processor(str(tiny_gemma3_dir), dtype="bfloat16")
    assert model.dtype == torch.bfloat16
    with pytest.raises(ValueError, match="unknown dtype"):
        load_model_and_processor(str(tiny_gemma3_dir), dtype="float8")


def test_qwen_processor_loads_without_a_video_processor(tiny_model_factory):
    _, processor = load_model_and_processor(str(tiny_model_factory("qwen2_5_vl")))
    assert not hasattr(processor, "video_processor")
    assert type(processor).__name__ == "Qwen2_5_VLImageOnlyProcessor"


@pytest.fixture
def online_without_network(monkeypatch, tmp_path):
    """Online mode whose every hub download fails the way a dropped connection does."""
    import transformers.utils.hub
    from huggingface_hub.utils import httpx

    monkeypatch.delenv("HF_HUB_OFFLINE", raising=False)
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", False)

    def refuse(*args, **kwargs):
        raise httpx.ConnectError("[Errno 111] Connection refused")

    monkeypatch.setattr(transformers.utils.hub, "hf_hub_download", refuse)
    monkeypatch.setattr(transformers.utils.hub, "snapshot_download", refuse)


def test_connection_error_online_is_one_line(online_without_network):
    with pytest.raises(ModelNotAvailableError) as info:
        load_model_and_processor("nobody-here/no-such-vlm")
    message = str(info.value)
    assert "\n" not in message
    assert "no-such-vlm" in message and "no network" in message and "local path" in message
    assert info.value.__cause__ is None and info.value.__suppress_context__


def test_remote_code_is_not_run_unless_asked(offline, tmp_path):
    import inspect
    import json

    from models.loading import load_config, load_processor

    for function in (load_model_and_processor, load_config, load_processor):
        assert inspect.signature(function).parameters["trust_remote_code"].default is False
    folder = tmp_path / "custom"
    folder.mkdir()
    ran = tmp_path / "remote-code-ran"
    (folder / "configuration_custom.py").write_text(f"open({str(ran)!r}, 'w').close()\n")
    (folder / "config.json").write_text(json.dumps(
        {"model_type": "custom-vlm", "auto_map": {"AutoConfig": "configuration_custom.CustomConfig"}}))
    with pytest.raises(ModelNotAvailableError) as info:
        load_model_and_processor(str(folder))
    assert "\n" not in str(info.value) and "trust_remote_code" in str(info.value)
    assert not ran.exists()
