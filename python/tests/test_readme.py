"""The README's Python section runs as written: its install command is the
one `.ci/run` runs, and its example, in a folder holding the walk's
`my_ct.nii` (converted from the shipped head CT, as the walk does), runs and
writes its picture."""

import os
import re
import subprocess
import sys

from conftest import ROOT, run_cli


def section(name: str) -> str:
    text = (ROOT / "README.md").read_text()
    start = text.index(f"## {name}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end >= 0 else None]


def blocks(text: str, info: str):
    return re.findall(rf"```{info}\n(.*?)```", text, flags=re.S)


def test_install_command_is_the_one_ci_runs():
    (install,) = blocks(section("From Python"), "sh")
    command = install.strip()
    assert command.startswith("python3 -m venv .venv") and "pip install ./python" in command
    ci = (ROOT / ".ci" / "run").read_text()
    assert command in ci, f".ci/run does not run the README's install command {command!r}"


def test_example_runs_as_written(cli, tmp_path):
    (example,) = blocks(section("From Python"), "python")
    assert len(example.strip().splitlines()) <= 16
    run_cli(cli, "convert", str(ROOT / "scenes" / "data" / "headsq_64x64x93_u16le.mhd"),
            str(tmp_path / "my_ct.nii"))
    script = tmp_path / "example.py"
    script.write_text(example + "\nimport json; print(json.dumps([front.stats, left.stats]))\n")
    res = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                         text=True, env=dict(os.environ))
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "blob.png").read_bytes().startswith(b"\x89PNG")
    first = res.stdout.splitlines()[0]
    assert first.startswith("(128, 128) "), first
    # The stated bound of the blob's render is within its budget.
    assert float(first.split()[2]) <= 1.0 + 1e-5
