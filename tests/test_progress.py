import io

from pipeline.progress import Progress


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_bar_redraws_in_place_on_a_terminal():
    out = _Tty()
    with Progress(10, "work", delay_s=0.0, stream=out) as bar:
        bar._every_s = 0.0
        for _ in range(10):
            bar.update()
    text = out.getvalue()
    assert text.count("\r") >= 2          # redrawn in place
    assert text.rsplit("\r", 1)[1].startswith("work: [") and "10/10" in text.rsplit("\r", 1)[1]
    assert "[##############################]" in text


def test_plain_lines_in_a_log_file_and_silent_when_disabled():
    out = io.StringIO()
    with Progress(10, "work", delay_s=0.0, stream=out) as bar:
        for _ in range(10):
            bar.update()
    assert "\r" not in out.getvalue()
    assert out.getvalue().strip().endswith("eta 0s")
    quiet = io.StringIO()
    with Progress(10, "work", enabled=False, delay_s=0.0, stream=quiet) as bar:
        bar.update(10)
    assert quiet.getvalue() == ""
