import subprocess
import sys

import pytest

from quadnav import __version__
from quadnav.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "quadnav", *args], capture_output=True, text=True)


def test_help_and_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert __version__ in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0


def test_unknown_subcommand_is_one_line():
    r = run_cli("flyaway")
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_dump_config_and_typo(tmp_path):
    r = run_cli("dump-config")
    assert r.returncode == 0 and "[planning]" in r.stdout
    bad = tmp_path / "typo.toml"
    bad.write_text("[gait]\nsped_mps = 0.3\n")
    r = run_cli("dump-config", "--config", str(bad))
    assert r.returncode == 1
    assert "gait.sped_mps" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
