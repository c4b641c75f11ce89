"""The FMUs and SSPs as other FMI tools see them.

Each tool is taken from an environment variable (VSCMG_OMSIMULATOR, VSCMG_FMUCHECK, VSCMG_FMUSIM)
or from PATH; a test whose tool is not found is skipped with the reason.  pythonfmu FMUs need
Python inside a non-Python host: ``tool_environment`` preloads this interpreter's libpython and
points the embedded interpreter at this environment's packages (README, "Using the FMUs in
other FMI tools").
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

TOOLS = {"omsimulator": ("VSCMG_OMSIMULATOR", "OMSimulator"), "fmucheck": ("VSCMG_FMUCHECK", "fmuCheck"),
         "fmusim": ("VSCMG_FMUSIM", "fmusim")}


def find_tool(key: str) -> Path | None:
    variable, program = TOOLS[key]
    given = os.environ.get(variable)
    if given:
        return Path(given) if Path(given).is_file() else None
    found = shutil.which(program)
    return Path(found) if found else None


def require_tool(key: str) -> Path:
    path = find_tool(key)
    if path is None:
        variable, program = TOOLS[key]
        pytest.skip(f"{program} not found: set {variable} or put it on PATH")
    return path


def tool_environment() -> dict:
    """What a non-Python host needs to run pythonfmu FMUs with this interpreter's packages."""
    libdir, library = sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY")
    site = [p for p in sys.path if p.endswith("site-packages")]
    return {**os.environ, "LD_PRELOAD": str(Path(libdir) / library), "PYTHONHOME": sys.base_prefix,
            "PYTHONPATH": os.pathsep.join(site)}


def run_tool(args, cwd: Path, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], cwd=cwd, capture_output=True, text=True, timeout=timeout,
                          env=tool_environment())


def read_dsres(path: Path) -> dict[str, np.ndarray]:
    """Time-varying signals of a MATLAB v4 'dsres' result file (OMSimulator's .mat), by name;
    of several samples at one time (events), the last one is kept."""
    from scipy.io import loadmat

    m = loadmat(str(path), chars_as_strings=False)
    chars, info, data = m["name"], m["dataInfo"], m["data_2"]
    names = ["".join(chars[:, i]).rstrip("\x00 ") for i in range(chars.shape[1])]
    time = data[0]
    keep = np.append(time[1:] != time[:-1], True)
    out = {"time": time[keep]}
    for i, name in enumerate(names):
        if info[0, i] == 2:
            column = abs(info[1, i]) - 1
            out[name] = np.sign(info[1, i]) * data[column][keep]
    return out
