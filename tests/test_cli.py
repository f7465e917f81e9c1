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
