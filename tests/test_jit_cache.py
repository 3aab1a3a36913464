"""covmj.jit_cache: numba caches of a package are dropped when a listed source changed, kept otherwise."""

from __future__ import annotations

from pathlib import Path

from covmj import jit_cache


def _package(tmp_path: Path) -> Path:
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "kernels.py").write_text("def solve(): return callee()\n")
    (pkg / "callee.py").write_text("def callee(): return 1\n")
    return pkg


def _caches(pkg: Path) -> list[Path]:
    made = [pkg / "__pycache__" / "kernels.solve-1.py311.nbi", pkg / "__pycache__" / "kernels.solve-1.py311.1.nbc"]
    for path in made:
        path.write_bytes(b"compiled")
    return made


def test_caches_are_dropped_when_a_callee_file_changes(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    module = str(pkg / "kernels.py")
    sources = ("kernels.py", "callee.py")
    cached = _caches(pkg)
    assert jit_cache.drop_stale(module, sources)  # no stamp yet: caches of unknown age go
    assert not any(p.exists() for p in cached)
    cached = _caches(pkg)  # numba compiled afresh and wrote its caches
    assert not jit_cache.drop_stale(module, sources)  # nothing changed: kept
    assert all(p.exists() for p in cached)
    (pkg / "callee.py").write_text("def callee(): return 2\n")  # only the callee's file changes
    assert jit_cache.drop_stale(module, sources)
    assert not any(p.exists() for p in cached)
    assert (pkg / "__pycache__" / jit_cache.STAMP).read_text() == jit_cache.sources_digest(
        [pkg / "kernels.py", pkg / "callee.py"])


def test_other_files_of_the_cache_folder_are_left_alone(tmp_path: Path) -> None:
    pkg = _package(tmp_path)
    pyc = pkg / "__pycache__" / "kernels.cpython-311.pyc"
    pyc.write_bytes(b"bytecode")
    _caches(pkg)
    jit_cache.drop_stale(str(pkg / "kernels.py"), ("kernels.py", "callee.py"))
    assert pyc.exists()


def test_the_real_packages_list_their_cross_file_callees() -> None:
    # orca's solve_all calls evasion.py; the period kernel calls physics/kernels.py, native.py, collisions.py and
    # the contact scan of covmj/contacts.py.
    import covmj.control.orca.kernels as orca_kernels
    import covmj.physics.period as period

    for module, sources in ((orca_kernels, ("kernels.py", "evasion.py")),
                            (period, ("period.py", "kernels.py", "native.py", "collisions.py", "../contacts.py"))):
        folder = Path(module.__file__).parent
        stamp = folder / "__pycache__" / jit_cache.STAMP  # written by the import (tests run in a writable tree)
        assert stamp.read_text() == jit_cache.sources_digest([folder / s for s in sources])
