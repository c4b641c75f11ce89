"""VSCMG Workbench: spacecraft attitude control and flywheel energy storage with VSCMGs."""

__version__ = "0.1.0"
