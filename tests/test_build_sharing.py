"""The README's test command builds the Rust code twice: ``pip install`` compiles
the extension (maturin, release), then ``cargo test --workspace --release``
compiles the tests. Cargo reuses a compiled crate only when its feature set is
the same in both builds, and one crate built twice rebuilds everything above it
(parquet, las, contextnet3d-core). rust/workspace-hack keeps the two feature
resolutions equal; this checks that a new dependency has not split them again.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# The one intended difference: the extension must leave libpython unlinked
# (pyo3's "extension-module"), a test binary must link it.
EXTENSION_ONLY = {"contextnet3d-py", "pyo3", "pyo3-ffi", "pyo3-build-config"}


def resolved_features(*selection: str) -> dict[str, frozenset[str]]:
    """``name version`` -> the features cargo resolves for it in that build."""
    command = ["cargo", "tree", "--offline", "--locked", "--prefix", "none", "--format", "{p}|{f}", *selection]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    packages: dict[str, frozenset[str]] = {}
    for line in filter(None, done.stdout.splitlines()):  # a blank line parts the members' trees
        package, _, features = line.removesuffix(" (*)").partition("|")
        name, version = package.split()[:2]
        packages[f"{name} {version}"] = frozenset(f for f in features.split(",") if f)
    return packages


@pytest.mark.skipif(shutil.which("cargo") is None, reason="cargo is not on PATH (the Rust toolchain is needed)")
def test_the_tests_resolve_every_dependency_as_the_extension_build_does() -> None:
    # What maturin builds (pyproject's [tool.maturin]) and what `cargo test
    # --workspace` builds: every member with its dev-dependencies.
    extension = resolved_features("-p", "contextnet3d-py", "--features", "extension-module", "-e", "normal,build")
    tests = resolved_features("--workspace", "-e", "normal,build,dev")
    split = {
        package: (sorted(features), sorted(tests.get(package, frozenset())))
        for package, features in extension.items()
        if package.split()[0] not in EXTENSION_ONLY and features != tests.get(package)
    }
    assert not split, (
        "these crates get other features in `cargo test --workspace` than in the extension's build, so the "
        f"tests compile them (and every crate above them) again: {split} (extension, tests). Turn the missing "
        "features on in rust/workspace-hack/Cargo.toml"
    )
    # The check itself: the intended difference is seen.
    (pyo3,) = [package for package in extension if package.startswith("pyo3 ")]
    assert "extension-module" in extension[pyo3] and "extension-module" not in tests[pyo3]
