"""Shared test fixtures.

``shared_data`` is ``../shared/data`` beside the project (real third-party files); a test
that uses it skips cleanly when it is absent, or when the file or folder it names in it
(``shared_data / "mavlink" / "x.bin"``) is.
"""
from __future__ import annotations

from pathlib import Path

import pytest

PROJECT_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = PROJECT_ROOT.parent / "shared" / "data"


class SharedPath:
    """A path below ``../shared/data``: joining a name that is not there skips the test."""

    def __init__(self, path: Path):
        self.path = path

    def __truediv__(self, name) -> "SharedPath":
        p = self.path / name
        if not p.exists():
            pytest.skip(f"shared data {p} is not present")
        return SharedPath(p)

    def __fspath__(self) -> str:
        return str(self.path)

    def __str__(self) -> str:
        return str(self.path)

    def __getattr__(self, name):                  # every other Path method and property
        return getattr(self.path, name)


@pytest.fixture(scope="session")
def shared_data() -> SharedPath:
    if not SHARED_DATA.is_dir():
        pytest.skip("../shared/data is not present")
    return SharedPath(SHARED_DATA)
