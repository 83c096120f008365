"""OpenAI-compatible chat/completions backend (an API, or a vLLM server of a checkpoint); standard library only."""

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


class RequestFailed(RuntimeError):
    """A request that still failed after all retries (or failed in a way retrying cannot fix)."""


class AuthRejected(RequestFailed):
    """The server refused the credentials: every other request would fail the same way, so the run stops."""


def image_data_url(image) -> str:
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
    ):
        self.url = base_url.rstrip("/") + "/chat/completions"
        self.model = model
        self.api_key_env = api_key_env
        self.api_key = os.environ.get(api_key_env) if api_key_env else None
        self.concurrency = max(1, concurrency)
        self.max_retries = max_retries
        self.timeout_s = timeout_s
        self.backoff_s = backoff_s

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
        return f"HTTP {code} from {self.url}: {hint} ({detail.strip()[:120] or 'no detail'})"

    def complete(self, prompt: dict, max_new_tokens: int) -> str:
        body = {
            "model": self.model,
            "messages": to_openai_messages(prompt),
            "temperature": 0,
            "max_tokens": max_new_tokens,
        }
        for attempt in range(self.max_retries + 1):
            wait = self.backoff_s * (2**attempt) * (1 + random.random() * 0.25)
            try:
                reply = self._post(body)
                return reply["choices"][0]["message"].get("content") or ""
            except urllib.error.HTTPError as error:
                detail = error.read()[:300].decode("utf-8", "replace")
                if error.code in AUTH_STATUS:
                    raise AuthRejected(self._auth_message(error.code, detail)) from None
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
        on_batch: Callable[[list[int], list], None] | None = None,
        progress: bool = True,
    ) -> list:
        """Completions in input order; a prompt whose request failed gets its RequestFailed instead of a str.

        AuthRejected is raised instead, after the requests in flight end: answers already saved stay saved."""
        from tqdm.auto import tqdm

        results: list = [None] * len(prompts)
        refused: list[AuthRejected] = []  # set by the first refusal; queued requests then are not sent

        def request(prompt: dict) -> str:
            if refused:
                raise refused[0]
            try:
                return self.complete(prompt, max_new_tokens)
            except AuthRejected as error:
                refused.append(error)
                raise

        with ThreadPoolExecutor(max_workers=self.concurrency) as pool, tqdm(
            total=len(prompts), desc="requests", unit="ex", disable=not progress
        ) as bar:
            futures = {pool.submit(request, prompt): i for i, prompt in enumerate(prompts)}
            for future in as_completed(futures):
                i = futures[future]
                try:
                    results[i] = future.result()
                except AuthRejected:
                    for pending in futures:
                        pending.cancel()
                    raise
                except RequestFailed as error:
                    results[i] = error
                if on_batch is not None:
                    on_batch([i], [results[i]])
                bar.update(1)
        return results
