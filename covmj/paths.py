"""Where covmj's data folders are: the one place that knows the two layouts.

In a source checkout (or an editable install) ``assets/`` and ``scenarios/`` sit beside
the ``covmj/`` package; a wheel ships them inside the package as ``covmj/_data/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _data_dir(name: str) -> Path:
    for candidate in (_PACKAGE / "_data" / name, _PACKAGE.parent / name):
        if candidate.is_dir():
            return candidate
    raise FileNotFoundError(
        f"covmj data folder {name!r} not found (looked in {_PACKAGE / '_data'} and {_PACKAGE.parent}); "
        "reinstall covmj"
    )


def assets_dir() -> Path:
    """Return the folder holding one sub-folder per MJCF model."""
    return _data_dir("assets")


def scenarios_dir() -> Path:
    """Return the folder holding the bundled scenario files."""
    return _data_dir("scenarios")


def model_xml(model: str) -> Path:
    """Return the path of ``assets/<model>/<model>.xml``."""
    return assets_dir() / model / f"{model}.xml"


def scene_xml(model: str) -> Path:
    """Return the path of ``assets/<model>/scene.xml``."""
    return assets_dir() / model / "scene.xml"
