"""Output files: judged before the work that fills them, so that a bad path costs nothing."""

from __future__ import annotations

import errno
import tempfile
from pathlib import Path

from ma2k_bus.errors import ConfigError


def check_writable(path: str | Path, what: str) -> None:
    """:class:`ConfigError` (naming ``what``) unless a file can be written at ``path``; its
    folder is created, nothing else is left behind."""
    p = Path(path)
    try:
        if p.is_dir():
            raise IsADirectoryError(errno.EISDIR, "Is a directory")
        p.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p.parent, prefix=f".{p.name}.", suffix=".probe"):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write {what} {p}: {exc.strerror or exc}") from exc


def check_folder(path: str | Path, what: str) -> None:
    """:class:`ConfigError` unless files can be written in the folder ``path`` (created)."""
    p = Path(path)
    try:
        p.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=p, prefix=".", suffix=".probe"):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write {what} in {p}: {exc.strerror or exc}") from exc
