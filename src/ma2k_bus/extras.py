"""Optional dependencies (the package's extras): judged before the work that needs them,
with the command that installs them."""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

from ma2k_bus.errors import ConfigError

#: extra -> the module it brings
MODULES = {"plot": "matplotlib", "ompl": "ompl"}


def install_command(extra: str) -> str:
    """The command that installs ``extra`` into the running environment, in the README's
    form (``.venv/bin/pip install -e '.[plot]'`` from the project's folder)."""
    pip = Path(sys.executable).with_name("pip")
    here = Path.cwd()
    try:
        shown = os.path.relpath(pip, here) if pip.is_relative_to(here) else str(pip)
    except ValueError:
        shown = str(pip)
    project = Path(__file__).resolve().parents[2]  # an editable install's source folder
    if not (project / "pyproject.toml").is_file():
        return f"{shown} install -e '.[{extra}]' (in the project's folder)"
    where = "." if project == here.resolve() else str(project)
    return f"{shown} install -e '{where}[{extra}]'"


def require(extra: str, what: str) -> None:
    """:class:`ConfigError` saying that ``what`` needs ``extra`` and how to install it,
    unless its module can be imported."""
    module = MODULES[extra]
    try:
        importlib.import_module(module)
    except ImportError:
        raise ConfigError(f"{what} needs {module}, which is not installed; install it with "
                          f"{install_command(extra)}") from None
