"""Turn whatever a model returned into one bounded string the parsers can read."""

from collections.abc import Mapping

# Answers sit at the end of a response, so only the tail is kept: this bounds the cost of every parse.
MAX_RESPONSE_CHARS = 8000


def bounded_tail(text: str, limit: int = MAX_RESPONSE_CHARS) -> str:
    """The last `limit` characters of `text` (all of it when shorter)."""
    return text if len(text) <= limit else text[-limit:]


def _content_text(content) -> str:
    if isinstance(content, str):
        return content
    if isinstance(content, Mapping):
        text = content.get("text")
        return text if isinstance(text, str) else ""
    if isinstance(content, (list, tuple)):
        return "".join(_content_text(part) for part in content)
    return ""


def _message_text(message) -> str:
    if isinstance(message, str):
        return message
    if isinstance(message, Mapping):
        return _content_text(message.get("content"))
    return ""


def completion_text(completion) -> str:
    """Plain text of a completion, cut to its last MAX_RESPONSE_CHARS characters.

    Accepts a string, bytes, one message dict, or a conversational list of messages
    (`[{"role": "assistant", "content": str | [{"type": "text", "text": ...}, ...]}]`);
    non-assistant messages in the list are skipped. Anything else gives "".
    """
    try:
        if isinstance(completion, str):
            text = completion
        elif isinstance(completion, (bytes, bytearray)):
            text = bytes(completion[-4 * MAX_RESPONSE_CHARS:]).decode("utf-8", errors="replace")
        elif isinstance(completion, Mapping):
            text = _message_text(completion)
        elif isinstance(completion, (list, tuple)):
            text = "\n".join(
                _message_text(m) for m in completion
                if not (isinstance(m, Mapping) and m.get("role", "assistant") != "assistant")
            )
        else:
            text = ""
    except Exception:  # a malformed structure (e.g. a self-referencing list) reads as no answer
        text = ""
    return bounded_tail(text)
