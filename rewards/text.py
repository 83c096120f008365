"""Turn whatever a model returned into one string the parsers can read.

The whole response is kept: the MET-Bench evaluator reads every line of a response (its default allows 4,096
new tokens), so an answer followed by a long tail still counts. The parsers stay linear in the length.
"""

from collections.abc import Mapping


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
    """Plain text of a completion, whole.

    Accepts a string, bytes (UTF-8, undecodable bytes replaced), one message dict, or a conversational list of
    messages (`[{"role": "assistant", "content": str | [{"type": "text", "text": ...}, ...]}]`, the assistant
    messages joined by newlines); non-assistant messages in the list are skipped. Anything else gives "".
    """
    try:
        if isinstance(completion, str):
            return completion
        if isinstance(completion, (bytes, bytearray)):
            return bytes(completion).decode("utf-8", errors="replace")
        if isinstance(completion, Mapping):
            return _message_text(completion)
        if isinstance(completion, (list, tuple)):
            return "\n".join(
                _message_text(m) for m in completion
                if not (isinstance(m, Mapping) and m.get("role", "assistant") != "assistant")
            )
    except Exception:  # a malformed structure (e.g. a self-referencing list) reads as no answer
        return ""
    return ""
