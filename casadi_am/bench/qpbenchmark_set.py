"""``casadi-am bench-qp --export-qpbenchmark DIR``: a problem set as a qpbenchmark test set.

qpbenchmark's command line loads a test set from a Python file defining a
``qpbenchmark.TestSet`` subclass named after the file (``casadi_am_allocation.py`` defines
``CasadiAmAllocation``). :func:`export_test_set` writes that file and, beside it, the
problems (:func:`~casadi_am.bench.problems.export`'s ``.npz``); the module needs only NumPy
and qpbenchmark, so the folder can be copied to a machine without casadi-am, and

    qpbenchmark DIR/casadi_am_allocation.py run --solver daqp

runs qpbenchmark's own harness on this controller's problems. The form is qpsolvers':
``l <= A x <= u`` becomes equality rows where ``l = u`` and inequality rows ``G x <= h``
(``A`` for each finite ``u``, ``-A`` for each finite ``l``); the bounds stay bounds.
"""

from __future__ import annotations

from pathlib import Path

from .._version import __version__
from ..io import write_text
from .problems import ProblemSet, export

_MODULE = '''"""casadi-am's {name} QPs ({count} problems) as a qpbenchmark test set.

Written by casadi-am {version} (``casadi-am bench-qp --problems {name} --export-qpbenchmark``);
the problems are in {npz}, beside this file. Run qpbenchmark's harness with

    qpbenchmark {module}.py run --solver daqp
"""

from pathlib import Path

import numpy as np
import qpbenchmark


def _problem(H, g, lb, ub, A, lo, up, name):
    """``lo <= A x <= up`` in qpsolvers' form: equalities, then ``G x <= h``."""
    eq = lo == up
    upper = ~eq & np.isfinite(up)
    lower = ~eq & np.isfinite(lo)
    G = np.vstack([A[upper], -A[lower]])
    h = np.concatenate([up[upper], -lo[lower]])
    return qpbenchmark.Problem(
        H,
        g,
        G if h.size else None,
        h if h.size else None,
        A[eq] if eq.any() else None,
        up[eq] if eq.any() else None,
        lb,
        ub,
        name,
    )


class {cls}(qpbenchmark.TestSet):
    """{title}."""

    @property
    def description(self) -> str:
        return "{description}"

    @property
    def title(self) -> str:
        return "{title}"

    @property
    def sparse_only(self) -> bool:
        return False

    def __iter__(self):
        with np.load(Path(__file__).with_name("{npz}")) as npz:
            data = {{key: npz[key] for key in npz.files}}
        for i in range(len(data["g"])):
            yield _problem(
                data["H"][i],
                data["g"][i],
                data["lb"][i],
                data["ub"][i],
                data["A"][i],
                data["l"][i],
                data["u"][i],
                f"{name}_{{i:05d}}",
            )
'''

_DESCRIPTIONS = {
    "allocation": "The reference-allocation QPs of casadi-am's closed-loop runs of the paper's "
    "three experiments (preset method and CLIK), and stress problems (saturating commands, "
    "states at and beyond the limits, near-singular weights): 6 variables, box constraints.",
    "mpc": "The QPs of casadi-am's error-based MPC baseline in closed-loop runs of the "
    "paper's three experiments: the condensed dense QP of 6N variables, velocity bounds, "
    "position and acceleration rows.",
}


def module_name(ps: ProblemSet) -> str:
    """The test set's file stem, ``casadi_am_<set>``."""
    return f"casadi_am_{ps.name}"


def export_test_set(ps: ProblemSet, folder: str | Path) -> Path:
    """Write ``ps`` as a qpbenchmark test set into ``folder`` (created if missing): the
    module ``casadi_am_<set>.py`` and its data ``casadi_am_<set>.npz``, each written
    atomically. Returns the module's path."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    stem = module_name(ps)
    export(ps, str(out / f"{stem}.npz"))
    title = f"casadi-am {ps.name} QPs"
    source = _MODULE.format(
        name=ps.name,
        count=len(ps.problems),
        version=__version__,
        npz=f"{stem}.npz",
        module=stem,
        cls=stem.title().replace("_", ""),
        title=title,
        description=_DESCRIPTIONS.get(ps.name, title),
    )
    path = out / f"{stem}.py"
    write_text(path, source)
    return path


__all__ = ["export_test_set", "module_name"]
