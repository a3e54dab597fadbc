"""CasADi Functions generated to C, compiled once and loaded back (``casadi.external``), and
the compile cache that keeps them.

The simulator's compiled path (``--compiled``) evaluates the plant, and for the preset method
the whole control period, as generated C instead of CasADi's virtual machine: the same
expressions, so the same numbers (the tests compare them), several times faster.

Libraries are cached in ``$CASADI_AM_CACHE`` (default ``~/.cache/casadi-am``, shared with the
generated QP backends and the generated MPC step), keyed by a hash of the generated source,
the CasADi version and the compiler flags: a model change makes a new library, a second
process reuses the first one's. Building needs ``gcc``.

The cache is safe under concurrency and damage (:func:`cache_entry`): an entry is a folder,
built complete in a private sibling and renamed into place in one step, with a manifest of
its files' SHA-256 written before the rename. Processes that need the same new entry at once
(a process pool or cluster nodes sharing ``$CASADI_AM_CACHE``) take turns on an advisory lock
(``flock`` on ``.<entry>.lock`` beside it): the first builds, the others wait and use its
entry instead of compiling the same source again. Where the file system has no ``flock``
each builds its own and one wins; none ever reads a file another is writing. An entry is
checked against its manifest before it is used (a library is never loaded before it is
checked: a truncated library mapped into a process kills it with SIGBUS), and rebuilt, with one
:class:`~casadi_am.exceptions.CacheWarning`, when a file is missing or differs. A cache
folder that cannot be written (read-only, full) gives way to a private temporary one, again
with one warning.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import casadi as ca

from .exceptions import CacheWarning, ConfigurationError
from .io import umask

FLAGS = (
    "-fPIC",
    "-shared",
    "-std=c99",
    "-finline-small-functions",
    "-fno-semantic-interposition",
    "-Wl,--no-undefined",
)
"""Flags of the compiled simulation Functions, with an optimisation level per library (every
symbol resolved when the library is linked: one it calls and does not link would end the
process that loads it, with exit code 127 and a line from the dynamic loader, where the build
fails with a message instead). ``-O1`` builds the 38 000-instruction plant step in about 4 s;
``-finline-small-functions`` with ``-fno-semantic-interposition`` inlines CasADi's one-line
helpers (``casadi_sq``, ``casadi_sign``, ``casadi_fmin``: global functions, which a shared
library would otherwise call through their interposable symbols): the step then runs as fast
as at ``-O2`` (20.7 against 22.9 us per control period, ``-fPIC``, alternated three times in
one run), built in the same 4 s where ``-O2`` takes 7 s, to the same bits (no fused
multiply-adds in ISO C mode, none in x86-64's baseline). The compiled loops call that
library instead of generating the plant again (``needs`` of :func:`compile_functions`). (The
MPC's QP data, as 14 400 straight-line Hessian entries, took over 2 minutes at ``-O1``; as a
Kronecker product, a loop, its library builds in about 5 s.)"""

MANIFEST = "manifest.json"
"""The file of a cache entry that lists its products with their SHA-256."""

_FULL = (errno.ENOSPC, errno.EDQUOT)
_private: Path | None = None
"""The private temporary cache used once the configured one proved unwritable."""


def configured_cache_dir() -> Path:
    """The cache folder the user asked for (``$CASADI_AM_CACHE``, default
    ``~/.cache/casadi-am``)."""
    return Path(os.environ.get("CASADI_AM_CACHE", Path.home() / ".cache" / "casadi-am"))


def cache_dir() -> Path:
    """Where compiled libraries are kept: :func:`configured_cache_dir`, or this process's
    private temporary cache once that proved unwritable."""
    return _private or configured_cache_dir()


def compiler_available() -> bool:
    """Whether generated C can be compiled here (``gcc`` on the PATH)."""
    return shutil.which("gcc") is not None


def sha256_file(path: Path) -> str:
    """The SHA-256 of the file ``path`` (hex), read in 1 MiB blocks."""
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _damage(folder: Path, products: Sequence[str]) -> str | None:
    """Why the entry ``folder`` cannot be used (``None``: it is complete and intact)."""
    try:
        manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return f"no {MANIFEST}"
    except (OSError, ValueError) as exc:
        return f"unreadable {MANIFEST} ({exc})"
    for name in products:
        path = folder / name
        if not path.is_file():
            return f"{name} is missing"
        if manifest.get(name) != sha256_file(path):
            return f"{name} ({path.stat().st_size} bytes) differs from its recorded SHA-256"
    return None


def _private_cache(folder: Path, exc: OSError) -> Path:
    """Switch this process to a private temporary cache, with one warning."""
    global _private
    if _private is not None and folder.is_relative_to(_private):
        raise ConfigurationError(
            f"the compile cache cannot be written: {folder}: {exc}; set CASADI_AM_CACHE to a "
            "writable folder"
        ) from exc
    try:
        _private = Path(tempfile.mkdtemp(prefix="casadi-am-cache-"))
    except OSError as err:
        raise ConfigurationError(
            f"the compile cache {folder.parent} cannot be written ({exc}), nor a temporary "
            f"folder ({err}); set CASADI_AM_CACHE to a writable folder"
        ) from err
    warnings.warn(
        f"the compile cache {configured_cache_dir()} cannot be written ({exc.strerror or exc}); "
        f"this process compiles into {_private} instead",
        CacheWarning,
        stacklevel=3,
    )
    return _private


def cache_entry(name: str, build: Callable[[Path], None], products: Sequence[str]) -> Path:
    """The cache folder ``name`` holding ``products`` (file names), built if needed.

    ``build(folder)`` writes the products (and whatever else it likes) into an empty private
    folder beside the entry; the manifest of the products' SHA-256 is added and the folder
    renamed into place. An entry another process placed first is used instead of ours. An
    existing entry is checked against its manifest and rebuilt when damaged (one
    :class:`~casadi_am.exceptions.CacheWarning`).

    Raises:
        ConfigurationError: neither the cache nor a temporary folder can be written.
        Whatever ``build`` raises (the private folder is removed).
    """
    folder = cache_dir() / name
    if _usable(folder, products, warn=False):
        return folder
    with _turn(folder):  # another process building this entry finishes first
        if _usable(folder, products, warn=True):
            return folder
        try:
            return _build_entry(folder, build, products)
        except OSError as exc:  # the cache folder cannot be written, or is full
            if exc.errno not in _FULL and not _unwritable(folder.parent):
                raise
            return _build_entry(_private_cache(folder, exc) / name, build, products)


def _usable(folder: Path, products: Sequence[str], warn: bool) -> bool:
    """Whether the entry ``folder`` exists and is intact; a damaged one warns (once, when
    ``warn``: on the check made before rebuilding it)."""
    if not folder.is_dir():
        return False
    why = _damage(folder, products)
    if why is not None and warn:
        warnings.warn(
            f"compile cache entry {folder} is damaged ({why}): rebuilding it",
            CacheWarning,
            stacklevel=3,
        )
    return why is None


@contextlib.contextmanager
def _turn(folder: Path) -> Iterator[None]:
    """Hold the advisory lock of the entry ``folder`` (module docstring). Where it cannot be
    taken (no ``fcntl``, a read-only cache, a file system without ``flock``) go on without it:
    the atomic rename of :func:`_place` is what keeps the cache correct, the lock only saves
    the duplicate compiles. The lock file is removed by its holder, after the entry is
    placed."""
    lock = folder.parent / f".{folder.name}.lock"
    try:
        import fcntl

        folder.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
    except (ImportError, OSError):
        yield
        return
    try:
        with contextlib.suppress(OSError):  # no flock here: go on without it
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)
        os.close(fd)


def _unwritable(folder: Path) -> bool:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        tempfile.TemporaryDirectory(dir=folder).cleanup()
    except OSError:
        return True
    return False


def _build_entry(folder: Path, build: Callable[[Path], None], products: Sequence[str]) -> Path:
    """:func:`cache_entry`'s build: into a private sibling of ``folder``, then placed."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    # "~", not ".": CasADi's CodeGenerator.generate refuses a prefix that contains its file
    # name ("<name>.c"), which ".<name>." followed by a random "c..." would.
    tmp = Path(tempfile.mkdtemp(prefix=f".{folder.name}~", dir=folder.parent))
    try:
        build(tmp)
        manifest = {p: sha256_file(tmp / p) for p in products}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        os.chmod(tmp, 0o777 & ~umask())  # mkdtemp's folder is private; a cache is shared
        _place(tmp, folder, products)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return folder


def _place(tmp: Path, folder: Path, products: Sequence[str]) -> None:
    """Rename the built entry ``tmp`` into ``folder``: over nothing, or over a damaged entry
    (moved aside first); an intact entry another process placed meanwhile is kept."""
    for _ in range(3):
        try:
            os.rename(tmp, folder)  # atomic; fails when folder exists and is not empty
            return
        except OSError as exc:
            if exc.errno not in (errno.EEXIST, errno.ENOTEMPTY):
                raise
        if _damage(folder, products) is None:
            return  # another process's complete entry: use it, discard ours
        aside = Path(tempfile.mkdtemp(prefix=f".{folder.name}.damaged.", dir=folder.parent))
        try:
            os.rename(folder, aside / "entry")
        except FileNotFoundError:
            pass  # another process moved it first
        finally:
            shutil.rmtree(aside, ignore_errors=True)
    raise ConfigurationError(f"compile cache entry {folder} could not be placed")


def compile_functions(
    name: str,
    functions: Sequence[ca.Function],
    link: Sequence[str] = (),
    opt: str = "-O1",
    needs: Sequence[Path] = (),
) -> dict[str, ca.Function]:
    """``functions`` generated into one C file, compiled (or found in the cache) and loaded:
    the loaded Functions by name, with the same inputs and outputs as the originals.

    Args:
        link: static libraries of CasADi's wheel to link (``libdaqpstat.a`` for a DAQP
            ``conic`` inside the functions); CasADi's headers are on the include path.
        opt: gcc's optimisation level (see :data:`FLAGS`).
        needs: libraries of this cache (:func:`compile_library`) whose Functions
            ``functions`` call as externals (``casadi.external``): linked by path, found
            at load time through the library's run path, and part of the cache key.

    Raises:
        ConfigurationError: no C compiler, or the build failed (its message included).
    """
    lib = compile_library(name, functions, link, opt, needs)
    return {fn.name(): ca.external(fn.name(), str(lib)) for fn in functions}


def compile_library(
    name: str,
    functions: Sequence[ca.Function],
    link: Sequence[str] = (),
    opt: str = "-O1",
    needs: Sequence[Path] = (),
    extra_source: str = "",
) -> Path:
    """The path of the cached library of ``functions`` (see :func:`compile_functions`),
    built where it is missing. ``extra_source``: C appended to the generated file (part of
    the cache key), which can call the functions by name."""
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
        source = Path(tmp, f"{name}.c").read_text(encoding="utf-8") + extra_source
    needed = [str(Path(p).resolve()) for p in needs]
    key = hashlib.sha256(
        "\0".join((ca.CasadiMeta.version(), opt, " ".join(FLAGS), *link, *needed, source)).encode()
    ).hexdigest()[:16]
    root = Path(ca.__file__).parent
    lib_name = f"lib{name}.so"

    def build(folder: Path) -> None:
        src = folder / f"{name}.c"
        src.write_text(source, encoding="utf-8")
        cmd = ["gcc", opt, *FLAGS, f"-I{root / 'include'}", "-o", str(folder / lib_name)]
        cmd += [str(src), *(str(root / lib) for lib in link)]
        for path in map(Path, needed):
            cmd += [f"-L{path.parent}", f"-l:{path.name}", f"-Wl,-rpath,{path.parent}"]
        proc = subprocess.run([*cmd, "-lm"], capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            raise ConfigurationError(f"compiling {name} failed: {proc.stderr[-1000:]}")

    return cache_entry(f"{name}_{key}", build, (lib_name,)) / lib_name


__all__ = [
    "FLAGS",
    "MANIFEST",
    "cache_dir",
    "cache_entry",
    "compile_functions",
    "compile_library",
    "compiler_available",
    "configured_cache_dir",
    "sha256_file",
]
