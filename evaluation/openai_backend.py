"""OpenAI-compatible chat/completions backend (an API, or a server of a checkpoint: `transformers serve`, `vllm serve`);
standard library only, and Pillow for the images."""

from __future__ import annotations

import base64
import io
import json
import os
import random
import socket
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor, as_completed

RETRY_STATUS = {408, 409, 425, 429, 500, 502, 503, 504}
AUTH_STATUS = {401, 403}
# The request itself is refused (an unknown model, too long a prompt, a field the server does not take): every
# other request of the run would be refused the same way, so the run stops instead of recording one failure each.
REJECT_STATUS = {400, 402, 404, 405, 413, 422}
MESSAGE_CHARS = 300


class RequestFailed(RuntimeError):
    """A request that still failed after all retries (or failed in a way retrying cannot fix)."""


class RequestRejected(RequestFailed):
    """The server refused the request in a way every other request shares: the run stops."""


class AuthRejected(RequestRejected):
    """The server refused the credentials."""


def server_message(body: bytes) -> str:
    """The error message of a reply body, on one line: OpenAI and vLLM (`{"error": {"message": ...}}`, or
    `{"message": ...}`), FastAPI and `transformers serve` (`{"detail": ...}`), else the body's text."""
    text = body.decode("utf-8", "replace")
    try:
        data = json.loads(text)
    except ValueError:
        data = None
    message = None
    if isinstance(data, dict):
        error = data.get("error")
        if isinstance(error, dict):
            error = error.get("message") or error.get("detail")
        message = error or data.get("message") or data.get("detail")
        if isinstance(message, list):  # FastAPI's validation errors: [{"loc": [...], "msg": ...}, ...]
            message = "; ".join(str(item.get("msg", item)) if isinstance(item, dict) else str(item) for item in message)
    message = " ".join(str(message if message else text).split())
    if len(message) > MESSAGE_CHARS:
        message = message[: MESSAGE_CHARS - 3] + "..."
    return message or "no detail"


def image_data_url(image) -> str:
    """A base64 PNG data URL of `image` in RGB, with any transparency composited onto white as the transformers
    image processors do (`convert_to_rgb`): a server may decode a PNG to RGB by dropping the alpha channel
    (`transformers serve` does), which turns a transparent background black: other pixels than the hf backend's."""
    from PIL import Image

    if "A" in image.getbands() or image.info.get("transparency") is not None:
        image = image.convert("RGBA")
        image = Image.alpha_composite(Image.new("RGBA", image.size, (255, 255, 255, 255)), image)
    buffer = io.BytesIO()
    image.convert("RGB").save(buffer, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buffer.getvalue()).decode("ascii")


def to_openai_messages(prompt: dict) -> list[dict]:
    """build_prompt's shape -> chat messages with images as base64 PNG data URLs, in placeholder order."""
    images = iter(prompt.get("images") or [])
    messages = []
    for message in prompt["prompt"]:
        content = message["content"]
        if isinstance(content, str):
            messages.append({"role": message["role"], "content": content})
            continue
        if message["role"] != "user" and all(part.get("type") == "text" for part in content):
            messages.append({"role": message["role"], "content": "".join(part["text"] for part in content)})
            continue
        parts = []
        for part in content:
            if part.get("type") == "text":
                parts.append({"type": "text", "text": part["text"]})
            elif part.get("type") == "image":
                try:
                    image = next(images)
                except StopIteration:
                    raise ValueError("prompt has more image placeholders than images") from None
                parts.append({"type": "image_url", "image_url": {"url": image_data_url(image)}})
        messages.append({"role": message["role"], "content": parts})
    return messages


class OpenAIBackend:
    def __init__(
        self,
        base_url: str,
        model: str,
        *,
        api_key_env: str | None = "OPENAI_API_KEY",
        concurrency: int = 8,
        max_retries: int = 5,
        timeout_s: float = 600.0,
        backoff_s: float = 1.0,
        seed: int | None = 0,
    ):
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.model = model
        self.api_key_env = api_key_env
        self.api_key = os.environ.get(api_key_env) if api_key_env else None
        self.concurrency = max(1, concurrency)
        self.max_retries = max_retries
        self.timeout_s = timeout_s
        self.backoff_s = backoff_s
        self.seed = seed  # sent with each request; servers that take one (OpenAI, vLLM, transformers) use it

    def _post(self, body: dict) -> dict:
        headers = {"Content-Type": "application/json"}
        if self.api_key:
            headers["Authorization"] = f"Bearer {self.api_key}"
        request = urllib.request.Request(self.url, data=json.dumps(body).encode("utf-8"), headers=headers)
        with urllib.request.urlopen(request, timeout=self.timeout_s) as response:
            return json.loads(response.read().decode("utf-8"))

    def _auth_message(self, code: int, detail: str) -> str:
        if not self.api_key_env:
            hint = "no API key is sent (api_key_env is off); name the variable that holds one with --api-key-env"
        elif not self.api_key:
            hint = f"${self.api_key_env} is not set; export it, or name another variable with --api-key-env"
        else:
            hint = f"the key in ${self.api_key_env} was refused"
        return f"HTTP {code} from {self.url}: {hint} ({detail[:120]})"

    def complete(self, prompt: dict, max_new_tokens: int) -> str:
        return self.complete_with_reason(prompt, max_new_tokens)[0]

    def complete_with_reason(self, prompt: dict, max_new_tokens: int) -> tuple[str, str | None]:
        """The completion and its finish_reason ("length" when max_tokens cut it)."""
        body = {
            "model": self.model,
            "messages": to_openai_messages(prompt),
            "temperature": 0,
            "max_tokens": max_new_tokens,
        }
        if self.seed is not None:
            body["seed"] = self.seed
        for attempt in range(self.max_retries + 1):
            wait = self.backoff_s * (2**attempt) * (1 + random.random() * 0.25)
            try:
                choice = self._post(body)["choices"][0]
                return choice["message"].get("content") or "", choice.get("finish_reason")
            except urllib.error.HTTPError as error:
                detail = server_message(error.read()[:4000])
                if error.code in AUTH_STATUS:
                    raise AuthRejected(self._auth_message(error.code, detail)) from None
                if error.code in REJECT_STATUS:
                    raise RequestRejected(f"HTTP {error.code} from {self.url}: {detail}") from None
                if error.code not in RETRY_STATUS or attempt == self.max_retries:
                    raise RequestFailed(f"HTTP {error.code} from {self.url}: {detail}") from None
                retry_after = error.headers.get("Retry-After") if error.headers else None
                if retry_after and retry_after.replace(".", "", 1).isdigit():
                    wait = max(wait, float(retry_after))
            except (urllib.error.URLError, TimeoutError, socket.timeout, ConnectionError) as error:
                if attempt == self.max_retries:
                    raise RequestFailed(f"no answer from {self.url}: {error}") from None
            except (KeyError, IndexError, TypeError, json.JSONDecodeError) as error:
                raise RequestFailed(f"unexpected reply from {self.url}: {error!r}") from None
            time.sleep(wait)
        raise AssertionError("unreachable")

    def generate(
        self,
        prompts: list[dict],
        *,
        max_new_tokens: int,
        on_batch: Callable[[list[int], list, list], None] | None = None,
        progress: bool = True,
    ) -> list:
        """Completions in input order; a prompt whose request failed gets its RequestFailed instead of a str.
        `on_batch(indices, texts, truncated)`: truncated is True where the server's finish_reason is "length".

        On the first RequestRejected, the queued requests are not sent and it is raised once those in flight end;
        the answers that came back meanwhile are passed to `on_batch` first, so a resumed run does not ask again."""
        from tqdm.auto import tqdm

        results: list = [None] * len(prompts)
        refused: list[RequestRejected] = []  # set by the first refusal; queued requests then are not sent

        def request(prompt: dict) -> tuple[str, str | None]:
            if refused:
                raise refused[0]
            try:
                return self.complete_with_reason(prompt, max_new_tokens)
            except RequestRejected as error:
                refused.append(error)
                raise

        with ThreadPoolExecutor(max_workers=self.concurrency) as pool, tqdm(
            total=len(prompts), desc="requests", unit="ex", disable=not progress
        ) as bar:
            futures = {pool.submit(request, prompt): i for i, prompt in enumerate(prompts)}
            for future in as_completed(futures):
                if future.cancelled():
                    continue
                i = futures[future]
                truncated = None
                try:
                    results[i], reason = future.result()
                    truncated = reason == "length"
                except RequestRejected:
                    for pending in futures:
                        pending.cancel()
                    continue
                except RequestFailed as error:
                    results[i] = error
                if on_batch is not None:
                    on_batch([i], [results[i]], [truncated])
                bar.update(1)
        if refused:
            raise refused[0]
        return results
