"""The progress policy: tqdm on a terminal, silent in a log or with --quiet."""

import io

import pytest

from pipeline.progress import ENV_FORCE, Progress


class _Tty(io.StringIO):
    def isatty(self):
        return True


def _run(stream, **kw):
    with Progress(10, "work", delay_s=0.0, stream=stream, **kw) as bar:
        for _ in range(10):
            bar.update()
    return stream.getvalue()


def test_bar_on_a_terminal(monkeypatch):
    monkeypatch.delenv(ENV_FORCE, raising=False)
    text = _run(_Tty())
    assert "work" in text and "10/10" in text and "\r" in text


def test_silent_in_a_log_file_unless_asked(monkeypatch):
    monkeypatch.delenv(ENV_FORCE, raising=False)
    assert _run(io.StringIO()) == ""
    monkeypatch.setenv(ENV_FORCE, "1")
    assert "10/10" in _run(io.StringIO())


@pytest.mark.parametrize("forced", ["", "1"])
def test_silent_when_disabled(monkeypatch, forced):
    monkeypatch.setenv(ENV_FORCE, forced)
    assert _run(_Tty(), enabled=False) == ""


def test_counts_even_when_silent():
    with Progress(5, "work", enabled=False) as bar:
        bar.update(3)
    assert bar.n == 3
