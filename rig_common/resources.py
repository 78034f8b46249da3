"""Locate the package's data files (config/…) in a source tree or an installed prefix."""

from __future__ import annotations

from pathlib import Path

_SOURCE_CONFIG = Path(__file__).resolve().parent.parent / "config"


def config_dir() -> Path:
    """The ``config/`` folder: the source tree's if present, else ``share/roller_rig/config``.

    The source tree wins so that an editable or symlink install reads the files a
    developer is editing; an installed package falls back to the ament share directory.
    """
    if _SOURCE_CONFIG.is_dir():
        return _SOURCE_CONFIG
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("roller_rig")) / "config"


def resolve_config(kind: str, name_or_path: str) -> Path:
    """Resolve ``name_or_path`` to a YAML file: an existing path, or ``config/<kind>/<name>.yaml``.

    Raises FileNotFoundError naming the candidates that were tried and the known names.
    """
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") and candidate.is_file():
        return candidate
    folder = config_dir() / kind
    named = folder / f"{name_or_path}.yaml"
    if named.is_file():
        return named
    known = sorted(p.stem for p in folder.glob("*.yaml"))
    raise FileNotFoundError(
        f"no {kind} file or name {name_or_path!r}: tried {candidate} and {named}; "
        f"known {kind}: {', '.join(known) or 'none'}"
    )


def config_check(kind: str):
    """A parameter check: the value must name a file in config/<kind>/ or be a YAML path."""

    def check(name_or_path: str) -> None:
        try:
            resolve_config(kind, name_or_path)
        except FileNotFoundError as error:
            raise ValueError(f"{name_or_path!r}: {error}") from None

    return check
