"""Right answers read off a prompt, for tests that stand in a perfect model for a trained one."""


def shell_oracle(prompt) -> str:
    """The right answer to a shell text prompt, read off the prompt itself."""
    text = "".join(part.get("text", "") for part in prompt["prompt"][-1]["content"])
    ball = int(text.split("The initial state is: ")[1][0])
    for line in text.split("Here are the moves played:\n")[1].split("\n\n")[0].splitlines():
        a, _, b = line.split()
        ball = {int(a): int(b), int(b): int(a)}.get(ball, ball)
    return f"FINAL ANSWER: {ball}"
