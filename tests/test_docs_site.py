"""The documentation site (``mkdocs.yml``): the user guide of ``docs/`` and an API reference
drawn from the docstrings, built with warnings as errors (a broken link between the pages, a
docstring whose arguments do not match its signature, a page missing from the navigation)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_the_site_builds_strict_with_every_guide_page_and_the_api(tmp_path):
    site = tmp_path / "site"
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(site)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    # Every page of the user guide is in the site and in mkdocs.yml's navigation.
    nav = (ROOT / "mkdocs.yml").read_text(encoding="utf-8")
    for page in (ROOT / "docs").glob("*.md"):
        assert f": {page.name}" in nav, f"{page.name} is not in mkdocs.yml's nav"
        assert (site / page.stem / "index.html").is_file() or page.stem == "index", page.name
    api = (site / "api" / "allocation" / "index.html").read_text(encoding="utf-8")
    assert "ReferenceAllocator" in api and "velocity_box" in api
    backends = (site / "api" / "backends" / "index.html").read_text(encoding="utf-8")
    assert "make_backend" in backends and "SolverSettings" in backends
