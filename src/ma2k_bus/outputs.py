"""Output files: judged before the work that fills them, so that a bad path costs nothing."""

from __future__ import annotations

import errno
import tempfile
from pathlib import Path

from ma2k_bus.errors import ConfigError


def _probe(folder: Path) -> None:
    """Create ``folder`` if need be and write (and remove) a file in it; OSError if not."""
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=folder, prefix=".", suffix=".probe"):
        pass


def check_writable(path: str | Path, what: str) -> None:
    """:class:`ConfigError` (naming ``what``) unless a file can be written at ``path``; its
    folder is created, nothing else is left behind."""
    p = Path(path)
    try:
        if p.is_dir():
            raise IsADirectoryError(errno.EISDIR, "Is a directory")
        _probe(p.parent)
    except OSError as exc:
        raise ConfigError(f"cannot write {what} {p}: {exc.strerror or exc}") from exc


def check_folder(path: str | Path, what: str) -> None:
    """:class:`ConfigError` unless files can be written in the folder ``path`` (created)."""
    p = Path(path)
    try:
        _probe(p)
    except OSError as exc:
        raise ConfigError(f"cannot write {what} in {p}: {exc.strerror or exc}") from exc
