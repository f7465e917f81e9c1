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
