#!/usr/bin/env python3
"""Build the native (C) Disturbance FMU: compile disturbance.c and zip it with its modelDescription.xml.

    python examples/native_disturbance/build.py --out native/Disturbance.fmu [--vscmgs 4] [--cc cc]

Needs a C compiler and the FMI 2.0 headers (fmpy ships them in ``fmpy/c-code``).  The FMU
runs anywhere its binary runs; no Python is involved once it is built.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement, indent, tostring

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "disturbance.c"
# value references: keep in step with the enum in disturbance.c
VR = {"tau_d": 0, "beta": 10, "r_N": 20, "I_T": 30, "gamma": 100, "Omega": 200, "offset": 300, "mu_earth": 303}
MODELS = ("none", "constant", "gravity_gradient")
"""The Python Disturbance's models this FMU implements, under the same Integer codes."""


def model_codes() -> dict[str, int]:
    """Each model's code, from the one list of the workbench (vscmg.core.disturbances: a parameter set
    written for the Python block selects the same model here)."""
    from vscmg.core.disturbances import DISTURBANCES

    return {name: DISTURBANCES.get(name).CODE for name in MODELS}


def fmi_headers() -> Path:
    import fmpy

    path = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (path / "fmi2Functions.h").is_file():
        raise SystemExit(f"build.py: FMI 2.0 headers not found in {path}")
    return path


def model_description(n: int) -> bytes:
    """modelDescription.xml of the native Disturbance for n units."""
    root = Element("fmiModelDescription", fmiVersion="2.0", modelName="Disturbance", guid=str(uuid.uuid4()),
                   description="Native (C) Disturbance: none, constant or gravity gradient torque",
                   generationTool="VSCMG Workbench examples/native_disturbance", variableNamingConvention="structured",
                   numberOfEventIndicators="0")
    SubElement(root, "CoSimulation", modelIdentifier="Disturbance", canHandleVariableCommunicationStepSize="true",
               canGetAndSetFMUstate="false", canSerializeFMUstate="false")
    units = SubElement(root, "UnitDefinitions")
    for name, base in (("1", {}), ("m", {"m": "1"}), ("rad", {"rad": "1"}), ("rad/s", {"rad": "1", "s": "-1"}),
                       ("N.m", {"kg": "1", "m": "2", "s": "-2"}), ("kg.m2", {"kg": "1", "m": "2"}),
                       ("m3/s2", {"m": "3", "s": "-2"})):
        SubElement(SubElement(units, "Unit", name=name), "BaseUnit", base)
    SubElement(root, "DefaultExperiment", startTime="0.0", stopTime="1000.0", stepSize="0.1")
    variables = SubElement(root, "ModelVariables")
    index: dict[str, int] = {}

    def real(name, vr, causality, unit, description, start=None, variability="continuous"):
        attrs = {"name": name, "valueReference": str(vr), "causality": causality, "variability": variability,
                 "description": description}
        if causality == "parameter":
            attrs["initial"] = "exact"
        sv = SubElement(variables, "ScalarVariable", attrs)
        real_attrs = {"unit": unit}
        if start is not None:
            real_attrs["start"] = repr(float(start))
        SubElement(sv, "Real", real_attrs)
        index[name] = len(variables)

    for i in range(3):
        real(f"tau_d[{i + 1}]", VR["tau_d"] + i, "output", "N.m", f"Disturbance torque, B component {i + 1} [N m]")
    for i in range(4):
        real(f"beta[{i}]", VR["beta"] + i, "input", "1", f"Attitude quaternion N->B, element {i}",
             start=1.0 if i == 0 else 0.0)
    for i in range(3):
        real(f"r_N[{i + 1}]", VR["r_N"] + i, "input", "m", f"Spacecraft position, N component {i + 1} [m]", start=0.0)
    for r in range(3):
        for c in range(3):
            real(f"I_T[{r + 1},{c + 1}]", VR["I_T"] + 3 * r + c, "input", "kg.m2",
                 f"Total inertia element [{r + 1},{c + 1}] in B [kg m^2]", start=0.0)
    for name, unit, what in (("gamma", "rad", "gimbal angle"), ("Omega", "rad/s", "wheel speed")):
        for j in range(n):
            real(f"{name}[{j + 1}]", VR[name] + j, "input", unit, f"{what} of unit {j + 1} (accepted, not used)",
                 start=0.0)
    for i in range(3):
        real(f"offset[{i + 1}]", VR["offset"] + i, "parameter", "N.m", f"Constant torque, B component {i + 1} [N m]",
             start=0.0, variability="fixed")
    real("mu_earth", VR["mu_earth"], "parameter", "m3/s2", "Gravitational parameter [m^3/s^2]", start=3.986004418e14,
         variability="fixed")
    codes = model_codes()
    choices = ", ".join(f"{code} = {name}" for name, code in codes.items())
    sv = SubElement(variables, "ScalarVariable", name="model", valueReference="0", causality="parameter",
                    variability="fixed", initial="exact", description=f"Disturbance model. Choices: {choices}")
    SubElement(sv, "Integer", start=str(codes["none"]))
    index["model"] = len(variables)

    structure = SubElement(root, "ModelStructure")
    feedthrough = [index[f"beta[{i}]"] for i in range(4)] + [index[f"r_N[{i}]"] for i in (1, 2, 3)] + [
        index[f"I_T[{r},{c}]"] for r in (1, 2, 3) for c in (1, 2, 3)]
    parameters = [index[f"offset[{i}]"] for i in (1, 2, 3)] + [index["mu_earth"], index["model"]]
    outputs, initial = SubElement(structure, "Outputs"), SubElement(structure, "InitialUnknowns")
    for i in (1, 2, 3):
        k = str(index[f"tau_d[{i}]"])
        SubElement(outputs, "Unknown", index=k, dependencies=" ".join(map(str, feedthrough)))
        SubElement(initial, "Unknown", index=k, dependencies=" ".join(map(str, sorted(feedthrough + parameters))))
    indent(root)
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + tostring(root)


def build(out: Path, n: int = 4, compiler: str = "cc", defines: tuple[str, ...] = ()) -> Path:
    """Compile and package the FMU; returns its path.  ``defines``: extra ``NAME=VALUE`` macros
    (the tests' fault injection, see disturbance.c)."""
    if n < 3:
        raise SystemExit(f"build.py: --vscmgs must be at least 3, got {n}")
    cc = shutil.which(compiler)
    if cc is None:
        raise SystemExit(f"build.py: C compiler '{compiler}' not found")
    platform = {"linux": "linux64", "darwin": "darwin64", "win32": "win64"}[sys.platform]
    suffix = {"linux64": ".so", "darwin64": ".dylib", "win64": ".dll"}[platform]
    with tempfile.TemporaryDirectory(prefix="native_disturbance_") as tmp:
        library = Path(tmp) / f"Disturbance{suffix}"
        codes = [f"-DMODEL_{name.upper()}={code}" for name, code in model_codes().items()]
        subprocess.run([cc, "-shared", "-fPIC", "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", f"-DN_UNITS={n}",
                        *codes, *(f"-D{d}" for d in defines), f"-I{fmi_headers()}", str(SOURCE), "-o", str(library),
                        "-lm"],
                       check=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
            z.writestr("modelDescription.xml", model_description(n))
            z.write(library, f"binaries/{platform}/Disturbance{suffix}")
            z.write(SOURCE, "sources/disturbance.c")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("native") / "Disturbance.fmu", help="FMU to write")
    parser.add_argument("--vscmgs", type=int, default=4, metavar="N", help="number of VSCMG units (default 4)")
    parser.add_argument("--cc", default="cc", help="C compiler (default cc)")
    args = parser.parse_args(argv)
    print(f"wrote {build(args.out, args.vscmgs, args.cc)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
