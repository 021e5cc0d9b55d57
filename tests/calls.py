"""Counting a function's calls in a test: how often a command reads the same state."""


def count_calls(monkeypatch, module, name: str) -> list:
    """Wrap module.name (for the test) so that each call is appended to the list returned."""
    calls: list = []
    real = getattr(module, name)

    def counted(*args, **kwargs):
        calls.append(args)
        return real(*args, **kwargs)

    monkeypatch.setattr(module, name, counted)
    return calls
