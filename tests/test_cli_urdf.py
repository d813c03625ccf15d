"""``planner urdf DH.toml -o OUT.urdf``."""

from __future__ import annotations

import subprocess
import sys

from planner._io import robots_dir
from planner.cli import main

IRB = robots_dir() / "irb2600"


def test_urdf_command_writes_the_committed_file(tmp_path, capsys):
    out = tmp_path / "sub" / "paper.urdf"
    assert main(["urdf", str(IRB / "paper.dh.toml"), "-o", str(out)]) == 0
    assert out.read_text() == (IRB / "irb2600_paper.urdf").read_text()
    assert "wrote" in capsys.readouterr().out
    assert [p.name for p in out.parent.iterdir()] == ["paper.urdf"]  # no temp files left


def test_urdf_command_to_stdout(capsys):
    assert main(["urdf", str(IRB / "abb.dh.toml")]) == 0
    assert capsys.readouterr().out == (IRB / "irb2600.urdf").read_text()


def test_bad_dh_file_one_line_exit_2(tmp_path):
    bad = tmp_path / "bad.dh.toml"
    bad.write_text(
        (IRB / "paper.dh.toml").read_text().replace('length_unit = "mm"', 'length_unit = "furlong"')
    )
    out = tmp_path / "out.urdf"
    r = subprocess.run(
        [sys.executable, "-m", "planner", "urdf", str(bad), "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "length_unit = 'furlong'" in lines[0]
    assert not out.exists()


def test_missing_field_and_missing_file_exit_2(tmp_path, capsys):
    bad = tmp_path / "nan.dh.toml"
    bad.write_text((IRB / "paper.dh.toml").read_text().replace("d = 445.0", "d = nan"))
    assert main(["urdf", str(bad), "-o", str(tmp_path / "x.urdf")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "joint 1 ('joint_1'): d = nan is not finite" in err[0]
    assert main(["urdf", str(tmp_path / "missing.toml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "missing.toml" in err[0]
