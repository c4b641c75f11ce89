"""Every command block of README.md runs, in the README's order, as a newcomer would type it after
the quick start (in a folder holding what the quick start builds: fmus/ and system.ssp), and the
outputs the README shows (``$ command`` lines followed by their output) are what the commands
print.  Long runs get a shorter ``--stop``.  The two install blocks themselves are run by CI
(the test command) and by hand; of the first only its ``vscmg run``, which later blocks use.
"""

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
STOP = 20.0
"""The longest simulated time a README command gets here [s]."""


def blocks(text: str) -> list[tuple[str, str, str]]:
    """(language, marker of the line before the block or '', content) of every fenced block."""
    found = []
    for match in re.finditer(r"(?:^(<!--[^\n]*-->)\n)?^```(\w*)\n(.*?)^```", text, flags=re.S | re.M):
        found.append((match.group(2), match.group(1) or "", match.group(3)))
    return found


def steps(text: str) -> list[tuple[str, str, str | None]]:
    """What to run, in order: ('sh', command, None), ('expect', command, first output line) or
    ('python', code, None)."""
    out = []
    for language, marker, content in blocks(text):
        if marker == "<!-- test-command -->":
            continue
        if marker == "<!-- run-command -->":  # install, build, run: the run is what later blocks need
            out += [("sh", part.strip(), None) for part in content.split("&&") if "vscmg" in part]
            continue
        if language == "sh":
            out += [("sh", line, None) for line in content.splitlines() if line.strip() and not line.startswith("#")]
        elif language == "python":
            out.append(("python", content, None))
        elif language == "":
            lines = content.splitlines()
            for i, line in enumerate(lines):
                if line.startswith("$ "):
                    out.append(("expect", line[2:], lines[i + 1] if i + 1 < len(lines) else ""))
    return out


def shortened(command: str) -> str:
    """The command as this test runs it: this interpreter for the venv's, and simulated time cut."""
    command = command.replace(".venv/bin/vscmg", "vscmg").replace(".venv/bin/python", "python")
    command = re.sub(r"(?<![\w/.-])vscmg ", '"$PY" -m vscmg ', command)
    command = re.sub(r"^python3? ", '"$PY" ', command)
    command = re.sub(r"\$\(python ", '$("$PY" ', command)
    command = re.sub(r"--stop[ =]([0-9.e+]+)", lambda m: f"--stop {min(float(m.group(1)), STOP):g}", command)
    if re.search(r"-m vscmg run(\s|$)", command):
        command += (f" --stop {STOP:g}" if "--stop" not in command else "") + " --no-plots"
    return command


@pytest.fixture
def workspace(system_ssp, fmus, tmp_path) -> Path:
    """What a fresh clone holds after the quick start, in a folder of its own."""
    (tmp_path / "fmus").mkdir()
    for name, path in fmus.items():
        shutil.copy2(path, tmp_path / "fmus" / f"{name}.fmu")
    shutil.copy2(system_ssp, tmp_path / "system.ssp")
    for name in ("build_fmus.py", "components", "examples", "vscmg"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def test_the_readme_lists_commands_of_every_kind():
    kinds = {kind for kind, _, _ in steps(README.read_text())}
    assert kinds == {"sh", "python", "expect"}
    assert shortened("vscmg run -p x --stop 5927") == '"$PY" -m vscmg run -p x --stop 20 --no-plots'
    assert shortened(".venv/bin/vscmg run") == '"$PY" -m vscmg run --stop 20 --no-plots'
    assert shortened("python build_fmus.py --only Sensors") == '"$PY" build_fmus.py --only Sensors'


@pytest.mark.slow
def test_every_readme_command_runs_in_order(workspace):
    env = {**os.environ, "PY": sys.executable, "MPLBACKEND": "Agg"}
    env.pop("VIRTUAL_ENV", None)
    for kind, command, expected in steps(README.read_text()):
        if kind == "python":
            done = subprocess.run([sys.executable, "-c", command], cwd=workspace, env=env, capture_output=True,
                                  text=True, timeout=600)
            assert done.returncode == 0, (command, done.stderr[-2000:])
            continue
        line = shortened(command)
        if line.startswith(". .venv/bin/activate"):
            continue  # this interpreter is the venv's already
        if line.startswith("export "):
            name = line.split()[1].split("=", 1)[0]
            value = subprocess.run(["bash", "-c", f'{line} && printf %s "${name}"'], cwd=workspace, env=env,
                                   capture_output=True, text=True, check=True).stdout
            assert value, line
            env[name] = value
            continue
        done = subprocess.run(["bash", "-c", line], cwd=workspace, env=env, capture_output=True, text=True,
                              timeout=900)
        if kind == "expect":
            assert done.returncode == 2, (command, done.stdout[-1000:], done.stderr[-1000:])
            assert done.stderr.splitlines()[0] == expected, command
        else:
            assert done.returncode == 0, (command, done.stdout[-1000:], done.stderr[-2000:])
