"""The shipped missions and campaigns (the project's ``missions/*.yaml`` and
``campaigns/*.yaml``): where they are, what each is, and a copy of them in a folder.

Installed, they are package data beside this file (``gcs/examples/missions``,
``gcs/examples/campaigns``, copied there when the package is built: setup.py); run from a
checkout, they are the checkout's own ``missions/`` and ``campaigns/``. Either way the two
folders sit side by side, as a campaign expects (it names its mission as
``../missions/NAME``), and a copy keeps that layout.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

import yaml

__all__ = ["KINDS", "Example", "ExamplesError", "copy_examples", "example_path",
           "examples_root", "list_examples", "missions_folder"]

KINDS: tuple[str, ...] = ("missions", "campaigns")
"""The two folders of examples, as named on disk."""


class ExamplesError(Exception):
    """No examples found, no such example, or a copy that would overwrite a changed file;
    str() is one line."""


@dataclass(frozen=True)
class Example:
    """One shipped file: its folder (``missions`` or ``campaigns``), name and first line of
    its ``description``."""

    kind: str
    path: Path
    description: str

    @property
    def name(self) -> str:
        """The file name, e.g. ``paper_lemniscate.yaml``."""
        return self.path.name


def _has_examples(root: Path) -> bool:
    return (root / "missions").is_dir() and any((root / "missions").glob("*.yaml"))


def examples_root() -> Path | None:
    """The folder holding ``missions/`` and ``campaigns/``: the installed package data, else
    the checkout this package runs from (a ``pyproject.toml`` two levels above this file),
    else None (a copy of the source without either)."""
    packaged = Path(__file__).resolve().parent
    if _has_examples(packaged):
        return packaged
    checkout = packaged.parents[1]
    if (checkout / "pyproject.toml").is_file() and _has_examples(checkout):
        return checkout
    return None


def _root() -> Path:
    root = examples_root()
    if root is None:
        raise ExamplesError("no shipped missions found: this copy of the package was installed "
                            "without its data (reinstall it with pip)")
    return root


def missions_folder() -> Path | None:
    """The shipped ``missions/`` folder, or None when there is none (`examples_root`)."""
    root = examples_root()
    return None if root is None else root / "missions"


def _description(path: Path) -> str:
    """The first line of the file's ``description`` (empty when it has none or is not a
    mapping): listing the examples never fails on one file."""
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return ""
    text = data.get("description", "") if isinstance(data, dict) else ""
    return " ".join(str(text).split()) if text else ""


def list_examples() -> list[Example]:
    """Every shipped mission, then every campaign, each sorted by name."""
    root = _root()
    return [Example(kind, path, _description(path))
            for kind in KINDS for path in sorted((root / kind).glob("*.yaml"))]


def example_path(name: str, kind: str = "missions") -> Path:
    """The shipped file ``name`` (``paper_lemniscate`` or ``paper_lemniscate.yaml``) of
    ``kind``; ExamplesError naming the ones there are when it is not shipped."""
    folder = _root() / kind
    path = folder / (name if name.endswith(".yaml") else f"{name}.yaml")
    if Path(name).name != name or not path.is_file():
        shipped = ", ".join(p.stem for p in sorted(folder.glob("*.yaml")))
        raise ExamplesError(f"{name}: no such shipped {kind[:-1]} (there are: {shipped})")
    return path


def copy_examples(dest: Path) -> list[Path]:
    """Copy the shipped missions and campaigns to ``dest/missions`` and ``dest/campaigns``
    (created as needed); return the files now there. A file already there with the same
    bytes is left alone; one that differs is never overwritten: ExamplesError before
    anything is copied."""
    root = _root()
    pairs = [(src, Path(dest) / kind / src.name)
             for kind in KINDS for src in sorted((root / kind).glob("*.yaml"))]
    for src, dst in pairs:
        if dst.exists() and (not dst.is_file() or dst.read_bytes() != src.read_bytes()):
            raise ExamplesError(f"{dst}: already there and different from the shipped "
                                "file; not overwritten (copy to another folder)")
    for src, dst in pairs:
        if not dst.exists():
            try:
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(src, dst)
            except OSError as exc:
                raise ExamplesError(f"{exc.filename or dst}: cannot write: "
                                    f"{exc.strerror}") from None
    return [dst for _, dst in pairs]
