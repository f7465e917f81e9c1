import subprocess
import sys


def test_help_lists_commands():
    out = subprocess.run([sys.executable, "-m", "pipeline", "--help"],
                         capture_output=True, text=True)
    assert out.returncode == 0
    assert "waterentry" in out.stdout


def test_no_command_exits_2():
    out = subprocess.run([sys.executable, "-m", "pipeline"], capture_output=True, text=True)
    assert out.returncode == 2


def test_atomic_outputs_get_normal_permissions(tmp_path):
    import os
    import stat

    from pipeline.ioutil import write_text

    p = tmp_path / "out.txt"
    write_text(p, "x")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_read_json_errors_name_the_file_and_what_it_holds(tmp_path):
    import pytest

    from pipeline.errors import InputError
    from pipeline.ioutil import read_json

    with pytest.raises(InputError, match=r"missing.json: entry state not found"):
        read_json(tmp_path / "missing.json", "entry state")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match=r"bad.json: entry state is not valid JSON"):
        read_json(bad, "entry state")
    good = tmp_path / "good.json"
    good.write_text('{"t_in_s": 0.5}')
    assert read_json(good, "entry state") == {"t_in_s": 0.5}


def test_a_command_loads_only_its_own_parts():
    """`waterentry simulate` builds only its own parser: the vision and report packages
    (OpenCV, matplotlib), which the tracking and the report need, stay unloaded (a fresh
    interpreter, so nothing is shared)."""
    import subprocess
    import sys

    code = ("import sys\nfrom pipeline.cli import build_parser, _command\n"
            "build_parser(only=_command(['simulate', '--help']))\n"
            "print(sorted(m for m in ('cv2', 'matplotlib', 'pipeline.vision', 'pipeline.report')"
            " if m in sys.modules))\n"
            "build_parser()\n"
            "print(sorted(m for m in ('matplotlib', 'pipeline.vision') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    # every command's parser (validate's included) loads the vision package, matplotlib
    # only once a report or a figure is made
    assert out.stdout.split("\n")[:2] == ["[]", "['pipeline.vision']"]
