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
