"""DAQP compiled from its C sources in the generated folder, instead of linked from CasADi's wheel.

The ``daqp`` step links ``libdaqpstat.a`` from CasADi's Python wheel: built for the machine the
wheel is for (x86-64 Linux here), so the folder cannot be built for another target. With
``CodegenOptions.solver_source`` the generator copies DAQP's C sources into the folder
(``daqp/``, with DAQP's MIT licence) and the ``Makefile`` compiles them, for the host and for the
microcontroller (``make mcu``): the folder then depends on nothing but a C compiler.

The sources are those of DAQP's source distribution on PyPI, version :data:`DAQP_VERSION`: the
DAQP that CasADi 3.6 to 3.8 bundle (its headers are those of the wheels' ``include/daqp`` but
for whitespace, compared on 3.6.7, 3.7.2 and 3.8.2), the one the adapter ``cam_qp_daqp.c`` is
written against (DAQP's API changed after it: 0.7 gave ``update_ldp`` another argument, 0.8
renamed it ``daqp_update_ldp``).
``solver_source`` is the downloaded ``daqp-0.5.1.tar.gz``, its unpacked folder, or ``"pypi"``
(downloaded into the compile cache, once, and checked against its SHA-256,
:data:`DAQP_SHA256`). ``pypi`` reads the file's address from the package index pip is
configured with (its JSON simple API, PEP 691: one small request and the 133 kB file, under a
second), and where that fails runs ``pip download`` with the build dependencies as wheels
(about 30 s on an empty pip cache: pip prepares an sdist's metadata by installing its build
requirements; ``--no-binary :all:`` would build those from source, Cython included, minutes).

DAQP's sources are compiled with ``-std=c99`` and the build's optimisation but not with the
folder's strict flags (``-Werror``: DAQP 0.5.1 has an unused parameter and a maybe-uninitialised
return that gcc reports); the generated code and the adapter keep them.
"""

from __future__ import annotations

import email.parser
import json
import os
import shutil
import ssl
import subprocess
import sys
import tarfile
import tempfile
import urllib.parse
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from ..compiled import cache_entry, sha256_file
from ..exceptions import CodegenError, ConfigurationError

DAQP_VERSION = "0.5.1"
"""The DAQP whose sources the folder compiles (see the module docstring)."""
PYPI = "pypi"
"""The ``solver_source`` that downloads DAQP's source distribution from PyPI."""
SDIST = f"daqp-{DAQP_VERSION}.tar.gz"
"""The file name of DAQP's source distribution."""
DAQP_SHA256 = "2e81a0bfa2f6e36e53c6fcc55d962c5b7f61d93a97909f6350c1fe26ce37af58"
"""SHA-256 of :data:`SDIST` (PyPI files never change: a download that differs is refused)."""
PIP_COMMAND = f"pip download daqp=={DAQP_VERSION} --no-deps --no-binary daqp -d DIR"
"""A command that downloads :data:`SDIST` by hand into ``DIR``, for the error messages."""
TIMEOUT_S = 300.0
"""How long a download may take before it is abandoned [s] (a network bound, not a result)."""
SOURCE_SOLVERS = ("daqp",)
"""The solvers whose C sources the folder can compile (qrqp is generated into the source
anyway; OSQP is not offered from its sources: not tried)."""
FOLDER = "daqp"
"""The subfolder of the generated folder that holds DAQP's headers, sources and licence (one
folder: DAQP's sources include its headers as ``"api.h"``, found beside them)."""
DAQP_HEADERS = (
    "api.h",
    "auxiliary.h",
    "bnb.h",
    "constants.h",
    "daqp.h",
    "daqp_prox.h",
    "factorization.h",
    "types.h",
    "utils.h",
)
DAQP_SOURCES = (
    "api.c",
    "auxiliary.c",
    "bnb.c",
    "daqp.c",
    "daqp_prox.c",
    "factorization.c",
    "utils.c",
)
"""DAQP :data:`DAQP_VERSION`'s headers (``csrc/include``) and sources (``csrc/src``)."""
_IN_SDIST = {
    **{h: f"csrc/include/{h}" for h in DAQP_HEADERS},
    **{c: f"csrc/src/{c}" for c in DAQP_SOURCES},
    "LICENSE": "LICENSE",
}
"""Each file :func:`copy_daqp_source` writes into :data:`FOLDER`, and where it is in the
source distribution."""


def daqp_files() -> list[str]:
    """The files :func:`copy_daqp_source` writes, relative to the generated folder."""
    return [f"{FOLDER}/{f}" for f in _IN_SDIST]


def daqp_sources() -> list[str]:
    """The C sources among :func:`daqp_files` (what the ``Makefile`` compiles)."""
    return [f"{FOLDER}/{f}" for f in DAQP_SOURCES]


def _unpacked(spec: Path, work: Path) -> Path:
    """The top folder of DAQP's source distribution: ``spec`` itself, or ``spec`` (a
    ``.tar.gz``) unpacked into ``work``."""
    if spec.is_dir():
        return spec
    if not spec.is_file():
        raise ConfigurationError(
            f"DAQP source {spec}: no such file or folder; expected {SDIST} "
            f"({PIP_COMMAND}), its unpacked folder, or {PYPI!r} to download it"
        )
    try:
        with tarfile.open(spec) as tar:
            tar.extractall(work, filter="data")
    except (tarfile.TarError, OSError) as exc:
        raise ConfigurationError(f"DAQP source {spec} is not a readable .tar.gz: {exc}") from exc
    tops = [p for p in work.iterdir() if p.is_dir()]
    if len(tops) != 1:
        raise ConfigurationError(f"DAQP source {spec}: expected one top folder, found {tops}")
    return tops[0]


def _checked(top: Path, spec: object) -> Path:
    """``top``, after checking that it is DAQP :data:`DAQP_VERSION`'s source distribution."""
    info = top / "PKG-INFO"
    if not info.is_file():
        raise ConfigurationError(f"DAQP source {spec}: no PKG-INFO in {top} (not an sdist)")
    meta = email.parser.Parser().parsestr(info.read_text(encoding="utf-8", errors="replace"))
    name, version = meta.get("Name", ""), meta.get("Version", "")
    if name.lower() != "daqp" or version != DAQP_VERSION:
        raise ConfigurationError(
            f"DAQP source {spec} is {name} {version}: the adapter is written against DAQP "
            f"{DAQP_VERSION} (the DAQP CasADi's wheel bundles; DAQP's API changed after it)"
        )
    for sub in _IN_SDIST.values():
        if not (top / sub).is_file():
            raise ConfigurationError(f"DAQP source {spec}: {sub} is missing from {top}")
    return top


def _download() -> Path:
    """DAQP's source distribution from the package index, kept in the compile cache (once;
    :func:`~casadi_am.compiled.cache_entry`), checked against :data:`DAQP_SHA256` (see the
    module docstring for the two ways)."""

    def fetch(folder: Path) -> None:
        part = folder / SDIST
        try:
            _from_index(part)
        except (OSError, ValueError, KeyError, StopIteration) as first:
            _with_pip(folder, first)
        got = sha256_file(part)
        if got != DAQP_SHA256:
            raise CodegenError(
                f"the downloaded {SDIST} has SHA-256 {got}, not DAQP {DAQP_VERSION}'s "
                f"{DAQP_SHA256}: refused; download it with `{PIP_COMMAND}` and pass its path"
            )

    return cache_entry(f"sources_daqp_{DAQP_VERSION}", fetch, (SDIST,)) / SDIST


def _index_url() -> str:
    """The package index pip installs from here: ``PIP_INDEX_URL``, pip's configured
    ``index-url``, or pip's default (PyPI)."""
    url = os.environ.get("PIP_INDEX_URL", "").split()
    if url:
        return url[0]
    run = subprocess.run(
        [sys.executable, "-m", "pip", "config", "get", "global.index-url"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    if run.returncode == 0 and run.stdout.strip():
        return run.stdout.strip()
    from pip._internal.models.index import PyPI  # pip's own default index, not restated

    return str(PyPI.simple_url)


def _from_index(part: Path) -> None:
    """:data:`SDIST` into ``part``, its address read from the index's JSON simple API."""
    cafile = os.environ.get("PIP_CERT") or None
    ctx = ssl.create_default_context(cafile=cafile)
    page = _index_url().rstrip("/") + "/daqp/"
    req = urllib.request.Request(page, headers={"Accept": "application/vnd.pypi.simple.v1+json"})
    with urllib.request.urlopen(req, timeout=60, context=ctx) as resp:
        files = json.load(resp)["files"]
    url = next(f["url"] for f in files if f["filename"] == SDIST)
    url = urllib.parse.urljoin(page, url)
    with urllib.request.urlopen(url, timeout=TIMEOUT_S, context=ctx) as resp:
        part.write_bytes(resp.read())


def _with_pip(tmp: Path, first: Exception) -> None:
    """:data:`SDIST` into ``tmp`` with ``pip download`` (only DAQP from its sources: its
    build requirements, which pip installs to read its metadata, come as wheels)."""
    # The very command the error messages name.
    cmd = [sys.executable, "-m", *PIP_COMMAND.replace("DIR", str(tmp)).split(), "-q"]
    try:
        run = subprocess.run(cmd, capture_output=True, text=True, timeout=TIMEOUT_S, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise CodegenError(
            f"downloading DAQP {DAQP_VERSION}'s sources failed: from the index ({first}), "
            f"then with pip ({exc}); download {SDIST} with `{PIP_COMMAND}` and pass its path"
        ) from exc
    if run.returncode != 0 or not (tmp / SDIST).is_file():
        raise CodegenError(
            f"downloading DAQP {DAQP_VERSION}'s sources failed: from the index ({first}), then "
            f"`{' '.join(cmd)}` (exit {run.returncode}); download {SDIST} with "
            f"`{PIP_COMMAND}` and pass its path:\n{run.stderr[-2000:]}"
        )


@contextmanager
def daqp_source_tree(spec: str | Path) -> Iterator[Path]:
    """The top folder of DAQP :data:`DAQP_VERSION`'s source distribution ``spec`` (a
    ``.tar.gz``, its unpacked folder, or :data:`PYPI`: downloaded once into the compile
    cache), checked, and unpacked into a temporary folder while the context lasts. The
    generator opens it before writing anything, so that a bad source leaves no half-written
    folder, and copies from it (:func:`copy_daqp_source`).

    Raises:
        ConfigurationError: ``spec`` is not DAQP :data:`DAQP_VERSION`'s source distribution.
        CodegenError: the download failed (``pip``'s message, and what to do instead).
    """
    path = _download() if str(spec) == PYPI else Path(spec)
    with tempfile.TemporaryDirectory() as work:
        yield _checked(_unpacked(path, Path(work)), spec)


def copy_daqp_source(tree: Path, folder: Path) -> None:
    """Copy DAQP's headers, C sources and licence (:func:`daqp_files`) from ``tree`` (a
    :func:`daqp_source_tree`) into ``folder``."""
    dst = folder / FOLDER
    dst.mkdir(parents=True, exist_ok=True)
    for name, sub in _IN_SDIST.items():
        shutil.copyfile(tree / sub, dst / name)


__all__ = [
    "DAQP_HEADERS",
    "DAQP_SOURCES",
    "DAQP_VERSION",
    "FOLDER",
    "PYPI",
    "SOURCE_SOLVERS",
    "copy_daqp_source",
    "daqp_files",
    "daqp_source_tree",
    "daqp_sources",
]
