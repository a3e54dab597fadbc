"""CasADi Functions generated to C, compiled once and loaded back (``casadi.external``).

The simulator's compiled path (``--compiled``) evaluates the plant, and for the preset method
the whole control period, as generated C instead of CasADi's virtual machine: the same
expressions, so the same numbers (the tests compare them), several times faster.

Libraries are cached in ``$CASADI_AM_CACHE`` (default ``~/.cache/casadi-am``, shared with the
generated QP backends), keyed by a hash of the generated source, the CasADi version and the
compiler flags: a model change makes a new library, a second process reuses the first one's.
Building needs ``gcc``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from collections.abc import Sequence
from pathlib import Path

import casadi as ca

from .exceptions import ConfigurationError

FLAGS = ("-fPIC", "-shared", "-std=c99")
"""Flags of the compiled simulation Functions, with an optimisation level per library:
``-O1`` builds the 50 000-instruction plant step in about 4 s and runs it as fast as ``-O2``
(21 us per control period, measured). (The MPC's QP data, as 14 400 straight-line Hessian
entries, took over 2 minutes at ``-O1``; as a Kronecker product, a loop, its library builds
in about 5 s.)"""


def cache_dir() -> Path:
    """Where compiled libraries are kept (``$CASADI_AM_CACHE``, default
    ``~/.cache/casadi-am``)."""
    return Path(os.environ.get("CASADI_AM_CACHE", Path.home() / ".cache" / "casadi-am"))


def compiler_available() -> bool:
    """Whether generated C can be compiled here (``gcc`` on the PATH)."""
    return shutil.which("gcc") is not None


def compile_functions(
    name: str, functions: Sequence[ca.Function], link: Sequence[str] = (), opt: str = "-O1"
) -> dict[str, ca.Function]:
    """``functions`` generated into one C file, compiled (or found in the cache) and loaded:
    the loaded Functions by name, with the same inputs and outputs as the originals.

    Args:
        link: static libraries of CasADi's wheel to link (``libdaqpstat.a`` for a DAQP
            ``conic`` inside the functions); CasADi's headers are on the include path.
        opt: gcc's optimisation level (see :data:`FLAGS`).

    Raises:
        ConfigurationError: no C compiler, or the build failed (its message included).
    """
    if not compiler_available():
        raise ConfigurationError(
            "the compiled path needs gcc on the PATH (Debian: apt-get install gcc); run "
            "without --compiled to use CasADi's virtual machine"
        )
    with tempfile.TemporaryDirectory() as tmp:
        cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
        for fn in functions:
            cg.add(fn)
        cg.generate(tmp + os.sep)
        source = Path(tmp, f"{name}.c").read_text(encoding="utf-8")
    key = hashlib.sha256(
        "\0".join((ca.CasadiMeta.version(), opt, " ".join(FLAGS), *link, source)).encode()
    ).hexdigest()[:16]
    root = Path(ca.__file__).parent
    folder = cache_dir() / f"{name}_{key}"
    lib = folder / f"lib{name}.so"
    if not lib.exists():
        folder.mkdir(parents=True, exist_ok=True)
        src = folder / f"{name}.c"
        src.write_text(source, encoding="utf-8")
        part = folder / f".lib{name}.{os.getpid()}.tmp"
        proc = subprocess.run(
            [
                "gcc",
                opt,
                *FLAGS,
                f"-I{root / 'include'}",
                "-o",
                str(part),
                str(src),
                *(str(root / lib) for lib in link),
                "-lm",
            ],
            capture_output=True,
            text=True,
            check=False,
        )
        if proc.returncode != 0:
            raise ConfigurationError(f"compiling {name} failed: {proc.stderr[-1000:]}")
        os.replace(part, lib)  # complete or absent, even with two processes building it
    return {fn.name(): ca.external(fn.name(), str(lib)) for fn in functions}


__all__ = ["FLAGS", "cache_dir", "compile_functions", "compiler_available"]
