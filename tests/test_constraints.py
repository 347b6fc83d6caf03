"""constraints.txt (CI's exact versions) agrees with pyproject.toml's ranges."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11

ROOT = Path(__file__).resolve().parents[1]


def _pins() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "constraints.txt").read_text(encoding="utf-8").splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        m = re.fullmatch(r"([A-Za-z0-9._-]+)==([A-Za-z0-9.+!_-]+)", line)
        assert m, f"constraints.txt holds names and == versions only, got {line!r}"
        pins[canonicalize_name(m.group(1))] = m.group(2)
    return pins


def _requirements() -> list[Requirement]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = list(meta["dependencies"])
    extras = meta["optional-dependencies"]
    for extra in ("dev", "docs", "studies", "compiler"):  # what CI installs ([dev]: [studies])
        reqs += extras.get(extra, [])
    # the project itself (adaptivebook[studies] inside [dev]) is installed from the tree
    return [req for req in map(Requirement, reqs) if canonicalize_name(req.name) != "adaptivebook"]


@pytest.mark.parametrize("req", _requirements(), ids=str)
def test_every_dependency_ci_installs_is_pinned_inside_its_range(req):
    pins = _pins()
    name = canonicalize_name(req.name)
    assert name in pins, f"{req.name} is a dependency but has no pin in constraints.txt"
    assert req.specifier.contains(pins[name], prereleases=True), (
        f"constraints.txt pins {req.name}=={pins[name]}, outside pyproject's {req.specifier}")


def test_no_addresses_in_the_constraints():
    text = (ROOT / "constraints.txt").read_text(encoding="utf-8")
    assert "://" not in text and " @ " not in text
