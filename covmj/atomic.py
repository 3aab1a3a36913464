"""Atomic file and folder writes, the folder swap, deferred interrupts, covmj's own leftovers.

Every file covmj writes goes through ``replacing`` (a temporary file made with ``mkstemp`` — ``O_EXCL`` —
in the target's folder, flushed to disk, then renamed onto the target), and every folder through
``temp_folder`` + ``swap_folder``: at every instant the target is absent, the complete old version or the
complete new one. Temporaries are named ``TEMP_PREFIX...``, so that what a killed process left behind is
recognised by its name (``is_leftover``, ``remove_leftovers``) and nothing else is ever touched. Files and
folders follow the umask. Outputs that exist and are not regular files (symbolic links, device nodes,
folders) are refused, never written through or replaced.
"""

from __future__ import annotations

import ctypes
import errno
import os
import shutil
import signal
import stat
import sys
import tempfile
import threading
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Collection, Iterator

TEMP_PREFIX = ".covmj-tmp-"
_STEM = 100  # characters of the target's name kept in a temporary's name (names are at most 255 bytes)
_PROBE_BYTES = 256 * 1024  # written and flushed by check_writable: a full disk or quota fails here, not at the end


def umask() -> int:
    """The process's umask (read without changing it for longer than two calls)."""
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temp_name(path: Path) -> str:
    return f"{TEMP_PREFIX}{path.name[:_STEM]}."


def check_regular(path: str | Path, what: str = "") -> None:
    """Raise a one-line ``ValueError`` if ``path`` exists and is not a regular file (link, device, folder, ...)."""
    path = Path(path)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as err:  # e.g. a file where a folder should be above it: the write would fail too
        raise ValueError(f"{what}{' ' if what else ''}{path}: {err.strerror or err}") from None
    if stat.S_ISREG(mode):
        return
    kind = ("a symbolic link" if stat.S_ISLNK(mode) else "a folder" if stat.S_ISDIR(mode)
            else "a device node" if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) else "not a regular file")
    raise ValueError(f"{what}{' ' if what else ''}{path}: is {kind}; expected a regular file or a new name")


@contextmanager
def replacing(path: str | Path, mode: str = "wb", *, newline: str | None = None) -> Iterator[IO]:
    """Yield a file open for writing that becomes ``path`` when the block ends without error.

    The temporary file is made with ``mkstemp`` (``O_EXCL``, so never through a planted link) in
    ``path``'s folder (created if absent), flushed and fsynced, given the umask's mode and renamed onto
    ``path``; on any error or interrupt it is removed and ``path`` is left as it was. A ``path`` that
    exists and is not a regular file is refused with a one-line ``ValueError``. Text modes write UTF-8.
    """
    if not mode.startswith("w"):
        raise ValueError(f"mode: expected a writing mode ('wb', 'w'), got {mode!r}")
    path = Path(path)
    check_regular(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=_temp_name(path), suffix=".tmp")
    try:
        text = "b" not in mode
        with os.fdopen(fd, mode, **({"encoding": "utf-8", "newline": newline} if text else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~umask())  # mkstemp makes 0600
        check_regular(path)  # again: something may have been put there meanwhile
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _sync_folder(path.parent)


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (``replacing``); return ``path``."""
    with replacing(path, "wb") as f:
        f.write(data)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (``replacing``); return ``path``."""
    return write_bytes(path, text.encode("utf-8"))


@contextmanager
def temp_folder(parent: str | Path, name: str) -> Iterator[Path]:
    """Yield a new empty folder in ``parent`` (made with ``mkdtemp``, named for ``name``); remove it at the end.

    Fill it, then ``swap_folder`` it onto its target; whatever is left at the temporary path when the
    block ends (an earlier version after a swap, or everything after an error) is removed.
    """
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=_temp_name(Path(name)), suffix=".tmp"))
    try:
        os.chmod(tmp, 0o777 & ~umask())  # mkdtemp makes 0700
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def swap_folder(new: str | Path, out: str | Path) -> None:
    """Make the folder ``new`` be ``out`` in one step; an earlier ``out`` ends up at ``new`` (the caller removes it).

    With ``renameat2(RENAME_EXCHANGE)`` where the system has it; elsewhere the old folder is renamed aside
    and restored if the second rename fails. Interrupts wait until the swap is done.
    """
    new, out = Path(new), Path(out)
    with deferred_interrupts():
        if not os.path.lexists(out):
            os.rename(new, out)
        elif not _exchange(new, out):
            aside = Path(tempfile.mkdtemp(dir=out.parent, prefix=_temp_name(out), suffix=".old.tmp"))
            os.rmdir(aside)
            os.rename(out, aside)
            try:
                os.rename(new, out)
            except BaseException:
                os.rename(aside, out)
                raise
            os.rename(aside, new)
    _sync_folder(out.parent)


_RENAME_EXCHANGE = 2  # renameat2 flag (Linux >= 3.15): swap two paths atomically


def _exchange(a: Path, b: Path) -> bool:
    """Swap ``a`` and ``b`` with one ``renameat2(RENAME_EXCHANGE)``; False where the system lacks it."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):  # the file system cannot exchange
        return False
    raise OSError(code, os.strerror(code), str(b))


def _sync_folder(folder: Path) -> None:
    """fsync a folder so that a rename in it survives a power cut; best effort (not every system allows it)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


_HELD = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends; a signal that came meanwhile is raised again then.

    In the main thread the Python handlers are swapped for ones that only note the signal (a process
    signal may be taken by any thread, e.g. a progress bar's monitor, so masking alone would not hold
    it); in other threads the signals are masked for this thread.
    """
    if threading.current_thread() is not threading.main_thread():
        if not hasattr(signal, "pthread_sigmask"):
            yield
            return
        old_mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(_HELD))
        try:
            yield
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, old_mask)
        return
    caught: list[int] = []
    old = {sig: signal.signal(sig, lambda signum, frame: caught.append(signum)) for sig in _HELD}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        for sig in dict.fromkeys(caught):
            signal.raise_signal(sig)


def is_leftover(path: str | Path) -> bool:
    """Whether ``path`` is named like one of covmj's temporaries (files and folders alike; by name only)."""
    return Path(path).name.startswith(TEMP_PREFIX)


def remove_leftovers(folder: str | Path) -> list[Path]:
    """Remove covmj's temporaries directly in ``folder`` (what a killed writer left); return what was removed.

    Only names starting with ``TEMP_PREFIX`` are touched; a link of that name is removed, never followed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for p in sorted(folder.iterdir()):
        if not is_leftover(p):
            continue
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
        else:
            p.unlink(missing_ok=True)
        removed.append(p)
    return removed


def check_replaceable_folder(out: str | Path, allowed: Collection[str], what: str = "") -> None:
    """Raise a one-line ``ValueError`` unless ``out`` may be swapped for a new folder.

    It must be absent, an empty folder, or a folder holding only names in ``allowed`` (replacing it as a
    whole deletes them); never a link (the swap would replace the link), a file, or the current folder.
    """
    out = Path(out)
    lead = f"{what}{' ' if what else ''}{os.fspath(out) or repr('')}"
    if os.path.basename(os.path.normpath(out)) in ("", ".", "..") or _is_cwd(out):
        raise ValueError(f"{lead}: is the current folder (or above it); expected a folder name such as runs/x")
    try:
        mode = os.lstat(out).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return  # absent (or below a file: check_writable names that)
    except OSError as err:  # e.g. a name longer than the file system allows
        raise ValueError(f"{lead}: {err.strerror or err}") from None
    if stat.S_ISLNK(mode):
        raise ValueError(f"{lead}: is a symbolic link; expected a folder")
    if not stat.S_ISDIR(mode):
        raise ValueError(f"{lead}: expected a folder, but it is a file")
    others = sorted(p.name for p in out.iterdir() if p.name not in allowed)
    if others:
        raise ValueError(f"{lead}: holds files that are not a covmj result ({', '.join(others[:3])}"
                         f"{', ...' if len(others) > 3 else ''}); expected a new folder or an earlier result")


def _is_cwd(path: Path) -> bool:
    try:
        return os.path.samefile(path, os.getcwd())
    except OSError:  # absent, or a name the file system refuses
        return False


def check_writable(path: str | Path, what: str = "", *, beside: bool = False,
                   probe_bytes: int = _PROBE_BYTES) -> Path:
    """Raise a one-line ``ValueError`` naming ``what`` and ``path`` unless covmj can write there; return the folder probed.

    ``path`` is a folder to write in (it, or its nearest existing ancestor, is probed); with ``beside``
    it is a file or folder to be made or replaced by a temporary beside it and a rename (its parent, or
    the parent's nearest existing ancestor, is probed). The probe writes and flushes ``probe_bytes`` real
    bytes, so a full disk, a quota, a read-only mount or missing permission fail here, before any work
    (permission bits say nothing to root); every missing name on the way must fit the file system's
    limits. The probe file is removed.
    """
    path = Path(path)
    lead = f"{what}{' ' if what else ''}{os.fspath(path) or repr('')}"
    target = path.absolute()
    ancestor = target.parent if beside else target
    missing = [target.name] if beside else []
    while not os.path.lexists(ancestor):
        missing.append(ancestor.name)
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ValueError(f"{lead}: {ancestor} is a file, not a folder")
    limit = _limit(ancestor, "PC_NAME_MAX", 255)
    for name in missing:
        if len(os.fsencode(name)) > limit:
            raise ValueError(f"{lead}: the name {name[:16]}... is {len(os.fsencode(name))} bytes long; this file "
                             f"system allows {limit}")
    if len(os.fsencode(str(target))) >= _limit(ancestor, "PC_PATH_MAX", 4096) - _STEM:
        raise ValueError(f"{lead}: the path is too long ({len(os.fsencode(str(target)))} bytes)")
    try:
        fd, probe = tempfile.mkstemp(dir=ancestor, prefix=f"{TEMP_PREFIX}probe.")
    except OSError as err:
        raise ValueError(f"{lead}: cannot write in {ancestor}: {err.strerror or err}") from None
    try:
        chunk = b"\0" * min(probe_bytes, 65536)
        left = probe_bytes
        while left > 0:
            left -= os.write(fd, chunk[:left])
        os.fsync(fd)
    except OSError as err:
        raise ValueError(f"{lead}: cannot write in {ancestor}: {err.strerror or err}") from None
    finally:
        os.close(fd)
        os.unlink(probe)
    return ancestor


def _limit(folder: Path, name: str, default: int) -> int:
    try:
        return int(os.pathconf(folder, name))
    except (OSError, ValueError):
        return default
