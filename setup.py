"""The build step pyproject.toml cannot say: the project's missions/*.yaml and
campaigns/*.yaml shipped as package data of gcs.examples (gcs/examples/missions,
gcs/examples/campaigns in the built package), copied from the top-level folders, where they
stay, so the repository holds each file once. An editable install reads the checkout's
folders instead (gcs.examples looks there), so nothing is copied for it."""

from __future__ import annotations

from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = Path(__file__).resolve().parent
EXAMPLES = ("missions", "campaigns")
TARGET = Path("gcs", "examples")


def example_files(build_lib: str) -> list[tuple[Path, Path]]:
    """(source, destination) of every shipped mission and campaign under ``build_lib``."""
    return [(src, Path(build_lib) / TARGET / kind / src.name)
            for kind in EXAMPLES for src in sorted((HERE / kind).glob("*.yaml"))]


class BuildWithExamples(build_py):
    """build_py, then the missions and campaigns copied into gcs/examples."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        for src, dst in example_files(self.build_lib):
            self.mkpath(str(dst.parent))
            self.copy_file(str(src), str(dst))

    def get_outputs(self, include_bytecode: bool = True) -> list[str]:
        outputs = list(super().get_outputs(include_bytecode))
        if getattr(self, "editable_mode", False):
            return outputs
        return outputs + [str(dst) for _, dst in example_files(self.build_lib)]


setup(cmdclass={"build_py": BuildWithExamples})
