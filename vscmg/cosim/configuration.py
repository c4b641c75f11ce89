"""What a run is set up from, checked before any FMU is instantiated: the SSP's system, its FMUs
(extracted, described, replacements checked against the connectors the diagram uses) and the
parameter values (the parameter set, then ``--set``), each typed as its FMU declares it.

The roles the metrics need ("plant", the power command) come from the system (``plant``,
``power_command``), not from component names.
"""

from __future__ import annotations

import functools
import math
import os
import re
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from fmpy import read_model_description

from vscmg.cosim.fmi import as_choice
from vscmg.cosim.ssp import (
    ArchiveIdentity,
    SystemInfo,
    check_connections,
    extract_member,
    kept,
    read_parameter_set,
    read_rates,
    read_system,
)
from vscmg.errors import ConfigurationError, SspError
from vscmg.roles import Roles
from vscmg.user_cache import temporary_prefix

INT32 = (-(2**31), 2**31 - 1)
"""Range of an FMI 2.0 Integer (fmi2Integer is a C int)."""






def _description_root(path: Path):
    """The root element of an FMU's modelDescription.xml, or None where it cannot be read (what
    cannot be is reported when fmpy reads the FMU)."""
    import zipfile

    from vscmg.cosim.ssp import parse_xml

    try:
        with zipfile.ZipFile(path) as z:
            return parse_xml(z.read("modelDescription.xml"), str(path))
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None


def _fmi_version(path: Path) -> str | None:
    """The fmiVersion an FMU's modelDescription.xml declares, or None where it cannot be read."""
    root = _description_root(path)
    return None if root is None else root.get("fmiVersion")


MODE_INPUTS_TOOL = "org.vscmg-workbench.mode-inputs"
"""The modelDescription VendorAnnotations tool that lists the inputs each choice of a mode
selector reads (written by vscmg.fmu.model_description)."""


def mode_inputs(path: Path) -> list[tuple[str, int, str, tuple[str, ...]]]:
    """(parameter, value, choice, inputs it reads) an FMU declares (MODE_INPUTS_TOOL); [] where it
    declares none or its modelDescription cannot be read (that is reported elsewhere)."""
    root = _description_root(path)
    if root is None:
        return []
    out = []
    for tool in root.iterfind("VendorAnnotations/Tool"):
        if tool.get("name") != MODE_INPUTS_TOOL:
            continue
        for reads in tool.iterfind("ModeInputs/Reads"):
            try:
                out.append((reads.get("parameter", ""), int(reads.get("value", "")), reads.get("choice", ""),
                            tuple(reads.get("inputs", "").split())))
            except ValueError:
                continue
    return out


def _check_member_sizes(where: str, path: Path) -> None:
    """ConfigurationError where an FMU's member expands to more than MAX_MEMBER_BYTES (what an SSP's
    members are held to): it would be unpacked for every instance."""
    import zipfile

    from vscmg.cosim.ssp import MAX_MEMBER_BYTES

    try:
        with zipfile.ZipFile(path) as z:
            largest = max(z.infolist(), key=lambda info: info.file_size, default=None)
    except (OSError, zipfile.BadZipFile):
        return  # not a zip archive: _describe says so
    if largest is not None and largest.file_size > MAX_MEMBER_BYTES:
        raise ConfigurationError(f"{where}: member '{largest.filename}' expands to {largest.file_size / 2**20:.0f} "
                                 f"MiB, more than the {MAX_MEMBER_BYTES / 2**20:.0f} MiB the workbench unpacks from "
                                 "an FMU")


def connector_kind(kind: str) -> str:
    """SSP connector type of an FMI type (an Enumeration travels as an Integer)."""
    return "Integer" if kind == "Enumeration" else kind


def parse_assignments(items: list[str] | None) -> dict[str, str]:
    """``['Controller.k=350', ...]`` -> ``{'Controller.k': '350'}`` with clear errors."""
    result = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigurationError(f"--set '{item}': expected Component.variable=value")
        name, value = item.split("=", 1)
        name = name.strip()
        if "." not in name:
            raise ConfigurationError(f"--set '{item}': expected Component.variable=value")
        if name in result:
            raise ConfigurationError(f"--set '{item}': {name} is set twice ('{result[name]}' and '{value.strip()}'); "
                                     "give it once")
        result[name] = value.strip()
    return result


def parse_replacements(items: list[str] | None) -> dict[str, str]:
    """``['Controller=my.fmu', ...]`` -> ``{'Controller': 'my.fmu'}`` with clear errors (one
    replacement a component)."""
    result: dict[str, str] = {}
    for item in items or []:
        if "=" not in item:
            raise ConfigurationError(f"--replace '{item}': expected Component=path/to/file.fmu")
        name, path = item.split("=", 1)
        if name.strip() in result:
            raise ConfigurationError(f"--replace '{item}': {name.strip()} is replaced twice; give it once")
        result[name.strip()] = path.strip()
    return result


_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:inf|infinity|nan)"
"""A decimal number as a user writes one (Python's float() also takes '3_5' as 35: refused)."""


def typed_value(variable, text, where: str):
    """The value of ``text`` as the FMI type of ``variable``; non-finite Reals and Integers outside
    the C int range are errors (an FMU would wrap or reject them later, less clearly)."""
    kind = variable.type
    invalid = ConfigurationError(f"{where}: '{text}' is not a valid {kind} value")
    if kind == "Real":
        if isinstance(text, str) and not re.fullmatch(_NUMBER, text.strip(), re.IGNORECASE):
            raise invalid
        try:
            value = float(text)
        except (TypeError, ValueError):
            raise invalid from None
        if not math.isfinite(value):
            raise ConfigurationError(f"{where}: '{text}' is not a finite Real value")
        return value
    if kind in ("Integer", "Enumeration"):
        try:
            text = as_choice(variable, text)
        except ValueError as exc:
            raise ConfigurationError(f"{where}: {exc}") from None
        if isinstance(text, str) and not re.fullmatch(_NUMBER, text.strip(), re.IGNORECASE):
            raise invalid
        try:
            f = float(text)
            value = int(f)
        except (TypeError, ValueError, OverflowError):
            raise invalid from None
        if f != value:
            raise invalid
        if not INT32[0] <= value <= INT32[1]:
            raise ConfigurationError(f"{where}: {text} is outside the range of an FMI Integer "
                                     f"({INT32[0]} .. {INT32[1]})")
        return value
    if kind == "Boolean":
        lowered = str(text).strip().lower()
        if lowered not in ("true", "false", "1", "0"):
            raise invalid
        return lowered in ("true", "1")
    return str(text)


def _resolved(name: str, path) -> Path:
    """The replacement's absolute path; ConfigurationError where its links loop."""
    try:
        return Path(path).resolve()
    except (RuntimeError, OSError) as exc:  # Python 3.11: RuntimeError('Symlink loop from ...')
        raise ConfigurationError(f"--replace {name}={path}: cannot follow its links ({exc})") from None


class SystemSetup:
    """An SSP's system with its FMUs extracted and described, replacements and parameters checked."""

    def __init__(
        self,
        ssp: str | Path = "system.ssp",
        parameter_set: str | None = None,
        overrides: Mapping[str, object] | None = None,
        replace: Mapping[str, str | Path] | None = None,
        extract_to: str | Path | None = None,
    ):
        """``extract_to``: a folder that holds this archive's FMUs only (its caller names it by
        the archive's content: a campaign worker's copy of the SSP), where they are extracted
        once and kept for every later set-up of the same archive; by default each set-up
        extracts them into a temporary folder that ``close`` removes."""
        self._workdir: Path | None = None
        self._tmp: Path | None = None  # this set-up's own folder, removed by close
        if parameter_set is not None and not str(parameter_set).strip():
            raise ConfigurationError("--parameters '': give a parameter set's name (vscmg info lists them)")
        try:
            self.system: SystemInfo = read_system(ssp, parameter_set)
        except SspError as exc:
            raise ConfigurationError(str(exc)) from None
        self.parameter_set_name = parameter_set or self.system.default_parameter_set
        self.overrides = {str(k): v for k, v in (overrides or {}).items()}
        self.replacements = {name: str(_resolved(name, p)) for name, p in (replace or {}).items()}
        # (destination component, input) -> (source component, output), one entry per connection
        self.sources = {(dc, di): (sc_, so) for sc_, so, dc, di in self.system.connections}
        self._tmp = Path(tempfile.mkdtemp(prefix=temporary_prefix("ssp")))
        self._workdir = self._tmp if extract_to is None else Path(extract_to)
        try:
            fmu_paths = {}
            for name, info in self.system.components.items():
                if name in (replace or {}):
                    continue
                try:
                    fmu_paths[name] = extract_member(self.system.path, info.source, self._workdir,
                                                     reuse=extract_to is not None)
                except (SspError, OSError) as exc:
                    where = f"extracting '{info.source}' of '{self.system.path}' into '{self._workdir}'"
                    raise ConfigurationError(str(exc) if isinstance(exc, SspError) else f"{where}: {exc}") from None
            identity = self._identity = ArchiveIdentity.of(self.system.path)
            self.descriptions = {name: self._member_description(name, path, identity)
                                 for name, path in fmu_paths.items()}
            for name, path in (replace or {}).items():
                fmu_paths[name] = self._check_replacement(name, Path(path))
            self.fmu_paths = {name: fmu_paths[name] for name in self.system.components}
            variables = {name: {v.name: v.causality for v in md.modelVariables}
                         for name, md in self.descriptions.items()}
            try:
                check_connections(self.system.path, self.system.components, self.system.connections, variables)
            except SspError as exc:
                raise ConfigurationError(str(exc)) from None
            self.parameters = self._collect_parameters(self.overrides)
            self._check_mode_inputs()
        except BaseException:
            self.close()
            raise

    @property
    def workdir(self) -> Path:
        """The folder the system's FMUs are extracted into (removed by ``close`` unless kept)."""
        return self._workdir

    @property
    def scratch(self) -> Path:
        """A folder of this set-up's own, removed by ``close`` (a run's temporary files)."""
        return self._tmp

    def _member_description(self, name: str, path: Path, identity: ArchiveIdentity):
        """``_describe`` of an FMU of the SSP, kept for the process: a campaign worker sets up the
        same system for every run, and reading the modelDescriptions is most of that.
        The key is the SSP file's ``identity`` (vscmg.cosim.ssp.ArchiveIdentity: every member's CRC among
        it) and the member's name; the descriptions are read, never changed."""
        key = ("description", identity, self.system.components[name].source)
        return kept(key, lambda: self._describe(name, path), copied=False)

    def _describe(self, name: str, path: Path, origin: str | None = None):
        """The modelDescription of component ``name``'s FMU, or a ConfigurationError naming it."""
        where = origin or f"component {name} ('{self.system.components[name].source}' in '{self.system.path}')"
        version = _fmi_version(path)
        if version not in (None, "2.0"):
            raise ConfigurationError(f"{where}: an FMI {version} FMU; the workbench runs FMI 2.0 co-simulation FMUs "
                                     "(not FMI 1.0 or 3.0)")
        try:
            md = read_model_description(str(path), validate=False)
        except Exception as exc:  # fmpy raises several types for a corrupt archive
            raise ConfigurationError(f"{where}: not a readable FMU ({type(exc).__name__}: {exc})") from None
        if md.coSimulation is None:
            raise ConfigurationError(f"{where}: the FMU does not support co-simulation")
        return md

    # -- configuration checks ----------------------------------------------------------
    def _check_replacement(self, name: str, path: Path) -> Path:
        if name not in self.system.components:
            raise ConfigurationError(
                f"--replace {name}=...: the system has no component '{name}' "
                f"(components: {', '.join(self.system.components)})")
        if not path.exists():
            raise ConfigurationError(f"--replace {name}={path}: file not found")
        if not path.is_file():
            kind = "a folder" if path.is_dir() else "not a regular file (a device, a pipe or a socket)"
            raise ConfigurationError(f"--replace {name}={path}: {kind}, not an FMU file")
        _check_member_sizes(f"--replace {name}={path}", path)
        md = self._describe(name, path, f"--replace {name}={path}")
        variables = {v.name: v for v in md.modelVariables}
        expected_types = {c: connector_kind(t) for c, (_, t) in self.system.components[name].connectors.items()}
        problems = []
        # what the diagram uses: every connected connector (parameters are checked when a set or
        # --set binds them, so a replacement need not have parameters nobody sets)
        used = {c for a, ca, b, cb in self.system.connections for comp, c in ((a, ca), (b, cb)) if comp == name}
        connectors = sorted((item for item in self.system.components[name].connectors.items() if item[0] in used),
                            key=lambda item: item[0])
        for connector, (kind, _) in connectors:
            v = variables.get(connector)
            if v is None:
                problems.append(f"missing {kind} '{connector}'")
                continue
            if v.causality != kind:
                problems.append(f"'{connector}' is {v.causality}, the system needs {kind}")
            want = expected_types.get(connector)
            if want and connector_kind(v.type) != want:
                problems.append(f"'{connector}' is {v.type}, the system needs {want}")
        if problems:
            shown = "; ".join(problems[:8]) + (f"; and {len(problems) - 8} more" if len(problems) > 8 else "")
            raise ConfigurationError(f"--replace {name}={path}: incompatible with component {name}: {shown}")
        self.descriptions[name] = md
        return path

    def _check_mode_inputs(self) -> None:
        """Refuse a mode whose inputs nothing in this system connects (PowerSystem.storage =
        external without a SOC_storage source would run with a state of charge of 0)."""
        connected = {(comp, connector.split("[")[0]) for comp, connector in self.sources}
        for name, path in self.fmu_paths.items():
            if name in self.replacements:
                declared = mode_inputs(path)
            else:
                key = ("mode inputs", self._identity, self.system.components[name].source)
                declared = kept(key, lambda path=path: mode_inputs(path), copied=False)
            if not declared:
                continue
            variables = {v.name: v for v in self.descriptions[name].modelVariables}
            for parameter, code, choice, inputs in declared:
                if parameter not in variables:
                    continue
                value = self.parameters[name].get(parameter, variables[parameter].start)
                try:
                    chosen = int(float(value))
                except (TypeError, ValueError):
                    continue
                missing = [i for i in inputs if (name, i) not in connected]
                if chosen != code or not missing:
                    continue
                full = f"{name}.{parameter}"
                given = (f"--set '{full}'" if full in self.overrides
                         else f"parameter set '{self.parameter_set_name}'" if self.parameter_set_name else "the FMU")
                others = [f"{c} ({n})" for p, c, n, i in declared if p == parameter and c != code
                          and all((name, x) in connected for x in i)]
                raise ConfigurationError(
                    f"{given}: {full} = {code} ({choice}) reads the input {', '.join(missing)}, which nothing in "
                    f"this system ({self.system.structure} of '{self.system.path}') connects, so it would run on the "
                    f"input's start value" + (f"; this system feeds {full} = {' or '.join(others)}" if others else ""))

    def _collect_parameters(self, overrides) -> dict[str, dict[str, object]]:
        """Every parameter value to set, by component: the parameter set's, then the system's own
        parameters given (``spacecraft.I_Ws[1]``: every block that models it, and the parameters
        derived from it), then each component's own (which win: model-mismatch studies)."""
        variables = {name: {v.name: v for v in md.modelVariables} for name, md in self.descriptions.items()}
        values: dict[str, dict[str, object]] = {name: {} for name in self.system.components}
        shared, derived = self.system.system_parameters, self.system.derived_parameters

        def assign(full: str, text, origin: str, allowed=("parameter",)):
            comp, _, var = full.partition(".")
            if comp not in variables:
                if any(name.startswith(comp + ".") for name in shared):
                    raise ConfigurationError(f"{origin} '{full}': not a parameter of the system ({comp}.* are "
                                             f"{', '.join(sorted({n.split('[')[0] for n in shared}))})")
                raise ConfigurationError(f"{origin} '{full}': no component '{comp}' "
                                         f"(components: {', '.join(variables)})")
            v = variables[comp].get(var)
            if v is None:
                raise ConfigurationError(f"{origin} '{full}': {comp} has no variable '{var}'")
            if v.causality not in allowed:
                raise ConfigurationError(f"{origin} '{full}': {comp}.{var} is an {v.causality}, not a parameter")
            values[comp][var] = typed_value(v, text, f"{origin} '{full}'")

        def users(name: str) -> list[tuple[str, str]]:
            return [(c, var) for c, var in shared.get(name, ()) if var in variables.get(c, {})]

        def current(name: str) -> float:
            """A system parameter's value: of the first block that has it (as set so far, else its start)."""
            comp, var = users(name)[0]
            return float(values[comp].get(var, variables[comp][var].start))

        if self.parameter_set_name is not None:
            try:
                entries = read_parameter_set(self.system, self.parameter_set_name)
            except SspError as exc:
                raise ConfigurationError(str(exc)) from None
            for full, _, text in entries:
                assign(full, text, f"parameter set '{self.parameter_set_name}'")
        given = [full for full in overrides if full in shared]
        for full in given:
            if not users(full):
                raise ConfigurationError(f"--set '{full}': no component of this system has that parameter")
            for comp, var in users(full):
                assign(f"{comp}.{var}", overrides[full], f"--set '{full}' (system parameter):")
        for (comp, var), sources in derived.items():
            if var in variables.get(comp, {}) and any(s in given for s in sources):
                values[comp][var] = sum(current(s) for s in sources)
        for full, text in overrides.items():
            if full not in shared:
                assign(full, text, "--set")
        return values

    @property
    def unit_count(self) -> int | None:
        """Number of VSCMG units of the plant (from its gamma outputs), if there is a plant."""
        if self.plant is None:
            return None
        return self.roles.unit_count(f"{self.plant}.{v.name}" for v in self.descriptions[self.plant].modelVariables
                                     if v.causality == "output")

    def component_sources(self) -> dict[str, str]:
        """Where each component's FMU comes from, as paths that still exist after the run."""
        archive = self.system.path.resolve()
        return {name: self.replacements.get(name, f"{archive}!/{self.system.components[name].source}")
                for name in self.system.components}

    @functools.cached_property
    def rates(self) -> dict[str, float]:
        """Component -> communication step [s] the parameter set gives (vscmg.cosim.ssp.read_rates)."""
        if self.parameter_set_name is None:
            return {}
        try:
            return read_rates(self.system, self.parameter_set_name)
        except SspError as exc:
            raise ConfigurationError(str(exc)) from None

    @functools.cached_property
    def roles(self) -> Roles:
        """What plays which part (vscmg.roles): as the SSD declares them (its roles annotation), else
        guessed from the FMUs' outputs (an SSP another tool wrote)."""
        if self.system.roles:
            return Roles.from_dict(self.system.roles)
        outputs = [f"{name}.{v.name}" for name, md in self.descriptions.items() for v in md.modelVariables
                   if v.causality == "output"]
        guessed = Roles.from_columns(outputs, self._guessed_power_command())
        return guessed if guessed.plant in self.descriptions else Roles(None, power_command=guessed.power_command)

    @property
    def plant(self) -> str | None:
        """The component playing the plant, or None."""
        return self.roles.plant

    @property
    def power_command(self) -> str | None:
        """``Component.output`` that drives the steering law's P_ref (the power the wheels are to
        track), or None."""
        return self.roles.power_command

    def _guessed_power_command(self) -> str | None:
        """Without declared roles: the source of P_ref of the component with input ``P_ref`` and output
        ``Omega_dot_c`` (docs/model.md §15 names), whatever the system calls it."""
        for name, md in self.descriptions.items():
            names = {(v.causality, v.name) for v in md.modelVariables}
            if {("input", "P_ref"), ("output", "Omega_dot_c[1]")} <= names and (name, "P_ref") in self.sources:
                return ".".join(self.sources[(name, "P_ref")])
        return None

    def close(self) -> None:
        """Delete the extracted archive, unless it is kept (``extract_to``), and the set-up's own
        folder (safe to call again)."""
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._tmp = None
        self._workdir = None

    def __del__(self):
        tmp = getattr(self, "_tmp", None)
        if tmp is not None and os.path.isdir(tmp):
            shutil.rmtree(tmp, ignore_errors=True)
