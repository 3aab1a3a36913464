"""Keep numba's on-disk caches honest when a compiled function's callees live in another file.

numba's ``cache=True`` keys a function's cache on its own source file only: when ``kernels.py`` calls
``evasion_target`` from ``evasion.py`` and only ``evasion.py`` changes, the next run loads the old machine
code of ``kernels.solve_all``, with the old ``evasion_target`` compiled into it, and never says so. In an
installed package the files do not change; in a development tree (an editable install) they do, and a
stale kernel silently runs old code. ``drop_stale(__file__, (...))``, called by a module with such
cross-file calls, keeps a digest of the listed source files next to the caches and deletes that
package's cache files when the digest changed, so numba compiles afresh. A read-only install (no
writable ``__pycache__``) is left alone: its files do not change.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: Name of the digest file kept in the package's ``__pycache__``.
STAMP = "covmj-jit-sources.sha1"


def sources_digest(paths: list[Path]) -> str:
    """SHA-1 over the files' names and contents, in the given order."""
    h = hashlib.sha1()
    for path in paths:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def drop_stale(module_file: str, sources: tuple[str, ...]) -> bool:
    """Delete the numba caches of ``module_file``'s package when any of ``sources`` (file names in that
    package, the caller's own included) changed since the last call; return whether it did."""
    package = Path(module_file).resolve().parent
    cache = package / "__pycache__"
    digest = sources_digest([package / name for name in sources])
    stamp = cache / STAMP
    try:
        if stamp.read_text() == digest:
            return False
    except OSError:
        pass  # no stamp yet: caches of unknown age
    try:
        stale = list(cache.glob("*.nb[ic]")) if cache.is_dir() else []
        for path in stale:
            path.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        tmp = cache / f"{STAMP}.tmp"
        tmp.write_text(digest)
        tmp.replace(stamp)
    except OSError:
        return False  # read-only install: its sources do not change
    return bool(stale)
