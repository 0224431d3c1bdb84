"""The type stubs of the compiled module match it (mypy's stubtest), and the package type-checks
with them."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_stubs_match_the_compiled_module():
    p = subprocess.run([sys.executable, "-m", "mypy.stubtest", "phyllo._native"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_package_and_the_docs_type_check(tmp_path):
    p = subprocess.run([sys.executable, "-m", "mypy", "--no-incremental", "--cache-dir", str(tmp_path),
                        "-p", "phyllo"], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
