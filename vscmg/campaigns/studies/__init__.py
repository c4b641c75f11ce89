"""The built-in studies: one TOML file each in this folder (``vscmg study NAME``)."""

from pathlib import Path

FOLDER = Path(__file__).resolve().parent


def builtin_studies() -> dict[str, Path]:
    """Name -> file of the studies shipped with the workbench."""
    return {p.stem: p for p in sorted(FOLDER.glob("*.toml"))}
