"""Reading input text files people write: UTF-8 (a byte-order mark is accepted and
dropped), any line ending; undecodable bytes and file-system problems become an error that
names the file and the line, never a traceback. And checking, before any work, that an
output file can be written."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path

from testbed.common.errors import InputError

MAX_INPUT_BYTES = 64 * 2**20  # an input deck or scenario larger than this is not a deck
# what a path that exists but is neither a file nor a folder is called in errors
NOT_REGULAR = "not a regular file (a pipe or a device)"


def is_special(path: Path) -> bool:
    """Whether ``path`` exists but is neither a regular file nor a folder (a named pipe, a
    device): reading it would wait for a writer, and "not found" would be wrong."""
    return path.exists() and not path.is_file() and not path.is_dir()


def read_text(path: str | Path, error: Callable[..., Exception] = InputError) -> str:
    """The text of an input file; ``error(message, path, line)`` on any problem."""
    path = Path(path)
    try:
        if path.is_dir():
            raise error("is a folder, expected a file", path)
        if is_special(path):
            raise error(f"{NOT_REGULAR}: expected a file", path)
        size = path.stat().st_size
        if size > MAX_INPUT_BYTES:
            raise error(f"file of {size / 2**20:.0f} MiB: larger than any input file this "
                        f"reads ({MAX_INPUT_BYTES / 2**20:.0f} MiB)", path)  # fmt: skip
        data = path.read_bytes()
    except OSError as exc:
        raise error(f"cannot read file: {exc.strerror or exc}", path) from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise error(f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset {exc.start} "
                    "(save the file as UTF-8)", path, line) from None  # fmt: skip


def check_writable(path: str | Path, option: str) -> None:
    """InputError naming ``option`` (e.g. ``--plot``) unless a file can be written at
    ``path``: not a folder, its folder there, and a file there or beside it openable for
    writing (nothing is changed) — so that a command finds out before it computes what it
    would write."""
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise InputError(f"{option} {path}: cannot write: is a folder, expected a file name")
    if not parent.is_dir():
        what = f"{parent} is a file, not a folder" if parent.exists() else (
            f"the folder {parent} does not exist")  # fmt: skip
        raise InputError(f"{option} {path}: cannot write: {what}")
    if not path.exists():
        check_folder_writable(parent, f"{option} {path}", path.name)
        return
    try:
        with open(path, "ab"):  # opened for appending, nothing written: unchanged
            pass
    except OSError as exc:
        raise InputError(f"{option} {path}: cannot write ({exc.strerror or exc})") from None


def check_folder_writable(folder: Path, where: str, name: str = "testbed") -> None:
    """InputError (``where``: what names the folder, e.g. ``--out DIR``) unless a file can
    be made in ``folder``: a trial file (``.NAME.…``), removed at once — permissions alone
    can mislead (root, an immutable or read-only mounted folder)."""
    try:
        fd, trial = tempfile.mkstemp(prefix=f".{name}.", dir=folder)
        os.close(fd)
        os.unlink(trial)
    except OSError as exc:
        raise InputError(f"{where}: cannot write ({exc.strerror or exc})") from None


def check_own_names(folder: Path, names: Mapping[str, bool], where: str, writer: str) -> None:
    """InputError (``where``: e.g. ``--out DIR``) if a name that ``writer`` writes in
    ``folder`` is there as the other kind: a folder where it writes a file (``names[name]``
    False) or a file where it writes a folder (True) — found before anything is done, not
    when the write fails."""
    for name, is_folder in names.items():
        p = folder / name
        if p.exists() and p.is_dir() != is_folder:
            raise InputError(f"{where}: its {name} is {'a folder' if p.is_dir() else 'a file'}, "
                             f"where {writer} writes its {'folder' if is_folder else 'file'} "
                             f"{name}: move it away or give another folder")  # fmt: skip
