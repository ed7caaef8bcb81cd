"""Reading the files jointlab takes in (experiments, sweeps, calibration, tuning, models, runs):
regular files of bounded size, UTF-8, TOML or XML without entity declarations; each failure a
:class:`ConfigError` naming the file. What a file *says* is checked by :mod:`jointlab.schema`."""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

from jointlab.errors import ConfigError


def check_name(where: str, value: Any) -> str:
    """A name that is safe as a file or folder name (no separators, no '..', no leading dot): the
    schema's :data:`~jointlab.schema.core.Name`, for names that come from elsewhere than a file
    (a Python argument, a flag)."""
    from jointlab.schema.core import Name, validate_value

    return validate_value(Name, value, where=where)


#: Largest file of each kind jointlab reads [bytes]: far above what jointlab writes or a person
#: types, far below what would exhaust memory. Anything larger is refused before it is read.
MAX_TOML_BYTES = 1 << 20  # 1 MiB: experiment, sweep, calibration and tuning files are a few kB
MAX_MODEL_BYTES = 64 << 20  # 64 MiB: an MJCF or URDF (meshes are separate files)
MAX_JSON_BYTES = 64 << 20  # a run's metadata, a sweep's records
MAX_RUN_BYTES = 8 << 30  # a run's CSV: 1000 s at 1 kHz of a 100-joint arm stays below this

#: Declarations that make an XML parser expand entities (the "billion laughs"): refused in models.
_XML_DECLARATIONS = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def _unreadable(path: Path, kind: str, exc: BaseException) -> ConfigError:
    """The one-line refusal of the ``kind`` file at ``path`` that could not be opened, read or
    decoded (``exc``): missing, a folder, not UTF-8, or the system's reason."""
    if isinstance(exc, FileNotFoundError):
        return ConfigError(f"{path}: no such {kind} file")
    if isinstance(exc, IsADirectoryError):
        return ConfigError(f"{path}: is a folder; expected a regular {kind} file")
    if isinstance(exc, UnicodeDecodeError):
        return ConfigError(f"{path}: the {kind} file is not UTF-8 text (byte {exc.start})")
    return ConfigError(f"{path}: cannot read the {kind} file: {getattr(exc, 'strerror', None) or exc}")


#: What opening or reading a file may raise: the system's errors, and ValueError for a NUL in the path.
_READ_ERRORS = (OSError, ValueError)


def check_input_file(path: str | Path, kind: str, *, max_bytes: int) -> os.stat_result:
    """The ``stat`` of ``path`` if it is a regular file of at most ``max_bytes``; else a one-line
    ConfigError saying what it is instead (missing, a folder, a FIFO or device, too large)."""
    path = Path(path)
    try:
        info = os.stat(path)
    except _READ_ERRORS as exc:
        raise _unreadable(path, kind, exc) from None
    _check_stat(path, info, kind, max_bytes)
    return info


def _check_stat(path: Path, info: os.stat_result, kind: str, max_bytes: int) -> None:
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{path}: is a folder; expected a regular {kind} file")
    if not stat.S_ISREG(info.st_mode):
        what = "a FIFO" if stat.S_ISFIFO(info.st_mode) else "a socket" if stat.S_ISSOCK(info.st_mode) else "a device"
        raise ConfigError(f"{path}: is {what}, not a regular {kind} file")
    _check_size(path, kind, info.st_size, max_bytes)


def _check_size(path: Path, kind: str, size: int, max_bytes: int, *, grew: bool = False) -> None:
    """Refuse a file of more than ``max_bytes`` (``grew``: found so while reading, after the check)."""
    if size > max_bytes:
        raise ConfigError(f"{path}: the {kind} file has {f'more than {max_bytes}' if grew else size} bytes; "
                          f"at most {max_bytes} are read")


def read_input_bytes(path: str | Path, kind: str, *, max_bytes: int) -> bytes:
    """The bytes of the ``kind`` file at ``path``, refused (one-line ConfigError) unless it is a
    regular file of at most ``max_bytes``. The file is opened without blocking and checked on the
    open descriptor, so a FIFO cannot hang the read and a file swapped after a check is caught."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except _READ_ERRORS as exc:
        raise _unreadable(path, kind, exc) from None
    try:
        _check_stat(path, os.fstat(fd), kind, max_bytes)
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            raw = fh.read(max_bytes + 1)
    except OSError as exc:
        raise _unreadable(path, kind, exc) from None
    finally:
        if fd >= 0:
            os.close(fd)
    _check_size(path, kind, len(raw), max_bytes, grew=True)  # grew since the check
    return raw


def decode_input_text(path: str | Path, kind: str, raw: bytes) -> str:
    """``raw``, the bytes of the ``kind`` file at ``path``, decoded as UTF-8 (a ConfigError naming
    the byte offset if they are not)."""
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _unreadable(Path(path), kind, exc) from None


def read_input_text(path: str | Path, kind: str, *, max_bytes: int) -> str:
    """:func:`read_input_bytes` decoded as UTF-8 (a ConfigError naming the byte offset if it is not)."""
    return decode_input_text(path, kind, read_input_bytes(path, kind, max_bytes=max_bytes))


def check_xml_text(where: str, text: str | bytes) -> None:
    """Refuse XML that declares a DOCTYPE or entities (entity expansion, "billion laughs", external
    entities): jointlab's model files never need them."""
    raw = text.encode("utf-8", "replace") if isinstance(text, str) else text
    match = _XML_DECLARATIONS.search(raw)
    if match:
        raise ConfigError(f"{where}: declares <!{match.group(1).decode().upper()}>; model files with a DOCTYPE or "
                          "entities are refused (entity expansion)")


def read_model_file(path: str | Path, kind: str) -> str:
    """The text of the model file (``kind`` "URDF" or "MJCF") at ``path``: a regular UTF-8 file of
    at most :data:`MAX_MODEL_BYTES`, with no DOCTYPE or entity declarations; else a ConfigError."""
    text = read_input_text(path, kind, max_bytes=MAX_MODEL_BYTES)
    check_xml_text(str(path), text)
    return text


def check_model_file(path: str | Path, kind: str) -> None:
    """The checks of :func:`read_model_file` for a file a library will read itself (by path)."""
    read_model_file(path, kind)


def read_toml(path: Path, kind: str) -> tuple[dict[str, Any], bytes]:
    """(the parsed document, its bytes) of the ``kind`` file at ``path`` (e.g. "experiment");
    a ConfigError naming the file when it is missing, not a regular file, larger than
    :data:`MAX_TOML_BYTES`, unreadable or not TOML. Never evaluates it."""
    import tomllib

    raw = read_input_bytes(path, kind, max_bytes=MAX_TOML_BYTES)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _unreadable(Path(path), kind, exc) from None
    try:
        return tomllib.loads(text), raw
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: not valid TOML: nested too deeply") from None
