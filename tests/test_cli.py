"""``python -m uuvlib``: bad arguments and bad output directories are refused before anything is simulated.

Issue 14, item 6: ``--out`` pointing at a file or at /sys, ``--t-final inf``/``0.001``, ``--step nan``/``1e308``
gave raw tracebacks (an unwritable directory only after all six simulations), and a symlink already in the
output directory was followed and its target overwritten.
"""

import subprocess
import sys

import pytest

from uuvlib.__main__ import OUTPUTS, main


def _refused(argv, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("extra, words", [
    (["--t-final", "inf"], "--t-final must be a number of seconds in [0.01, 1e5]"),
    (["--t-final", "0.001"], "--t-final must be a number of seconds in [0.01, 1e5]"),
    (["--t-final", "25.005"], "--t-final must be a whole number of sample periods"),
    (["--step", "nan"], "--step must be a number of metres in [-1000, 1000]"),
    (["--step", "1e308"], "--step must be a number of metres in [-1000, 1000]"),
])
def test_bad_numbers_are_refused_with_the_argument_and_its_range(tmp_path, capsys, extra, words):
    err = _refused(["--out", str(tmp_path / "out")] + extra, capsys)
    assert words in err
    assert not (tmp_path / "out").exists()          # refused before anything was created


def test_out_pointing_at_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep me")
    assert "--out must be a directory" in _refused(["--out", str(f)], capsys)
    assert f.read_text() == "keep me"


def test_out_where_nothing_can_be_written_is_refused_before_simulating(capsys):
    err = _refused(["--out", "/sys/uuvlib-report"], capsys)
    assert "cannot write there" in err


def test_a_symlink_in_the_output_directory_is_not_followed(tmp_path, capsys):
    target = tmp_path / "precious.txt"
    target.write_text("secret")
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.md").symlink_to(target)
    err = _refused(["--out", str(out), "--t-final", "1"], capsys)
    assert "metrics.md is a symbolic link" in err
    assert target.read_text() == "secret"
    assert not (out / "comparison.png").exists()     # nothing written at all


def test_the_report_writes_its_files(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "uuvlib", "--out", str(tmp_path), "--t-final", "2"],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(OUTPUTS)
