"""The ``chairprep`` command line, in-process and as the installed console script."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

import chairprep
from chairprep.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0
    assert chairprep.__version__ in capsys.readouterr().out


def test_help_lists_the_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    out = capsys.readouterr().out
    assert "stable-poses" in out and "examples" in out


def test_stable_poses_writes_json_in_the_annotation_convention(tmp_path, capsys):
    out = tmp_path / "poses.json"
    assert main(["stable-poses", "example:cuboid", "--json", str(out)]) == 0
    assert "6 stable poses" in capsys.readouterr().out
    data = json.loads(out.read_text())
    assert len(data["stable_poses"]) == 6
    heights = sorted(round(p["height"], 2) for p in data["stable_poses"])
    assert heights == [0.05, 0.05, 0.1, 0.1, 0.15, 0.15]
    assert len(data["stable_poses"][0]["rotation"]) == 3


def test_mesh_file_input(tmp_path, capsys):
    path = tmp_path / "prism.stl"
    chairprep.objects.example("triangular_prism").export(path)
    assert main(["stable-poses", str(path), "--n-pitch", "9", "--n-roll", "9"]) == 0
    assert "5 stable poses" in capsys.readouterr().out


def test_errors_exit_1_with_a_message(tmp_path, capsys):
    assert main(["stable-poses", str(tmp_path / "missing.obj")]) == 1
    assert "error" in capsys.readouterr().err
    assert main(["stable-poses", "example:nope"]) == 1
    assert "unknown example" in capsys.readouterr().err
    assert main(["stable-poses", "example:cuboid", "--n-pitch", "0"]) == 1
    assert "n_pitch" in capsys.readouterr().err


def test_no_command_prints_help(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().out


def test_console_script_is_installed():
    exe = shutil.which("chairprep")
    cmd = [exe] if exe else [sys.executable, "-m", "chairprep"]
    done = subprocess.run([*cmd, "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and chairprep.__version__ in done.stdout
