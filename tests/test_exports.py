import casadi_am


def test_every_name_in_all_resolves():
    for name in casadi_am.__all__:
        assert getattr(casadi_am, name) is not None, name


def test_all_is_sorted_and_unique():
    """Unique, and in ruff's RUF022 order: SCREAMING_CASE names, then CamelCase, then the
    rest, each group sorted."""
    names = list(casadi_am.__all__)
    assert len(set(names)) == len(names)

    def group(n: str) -> int:
        if n.isupper():
            return 0
        return 1 if n[0].isupper() else 2

    assert names == sorted(names, key=lambda n: (group(n), n))


def test_unreachable_is_value_error():
    assert issubclass(casadi_am.UnreachableError, ValueError)
    assert issubclass(casadi_am.UnreachableError, casadi_am.CasadiAmError)


def test_every_error_survives_pickling():
    """Errors cross process boundaries (``compare --jobs``): each one, pickled and loaded,
    has the same type and message (and its data)."""
    import inspect
    import pickle

    import numpy as np

    from casadi_am import exceptions as ex

    samples = {
        ex.UnreachableError: ex.UnreachableError([0.0, 0.0, 0.5], 0.29, "detail"),
        ex.EnvelopeError: ex.EnvelopeError("rho0", [0.1], "too small", [0.12]),
        ex.LemmaWarning: ex.LemmaWarning([0.25] * 3, [1.4] * 3),
        ex.LimitsError: ex.LimitsError("arm", [1.0], [0.0]),
        ex.MeasurementError: ex.MeasurementError("p_E", [np.nan, 0.0, 0.0]),
        ex.UnknownBackendError: ex.UnknownBackendError("nope", ["daqp", "osqp"]),
        ex.BackendNotInstalledError: ex.BackendNotInstalledError("piqp", "piqp", "solvers"),
        ex.UnknownPlantError: ex.UnknownPlantError("gazebo", ["casadi", "mujoco"]),
        ex.PlantNotInstalledError: ex.PlantNotInstalledError("mujoco", "mujoco", "mujoco"),
    }
    classes = [
        c
        for _, c in inspect.getmembers(ex, inspect.isclass)
        if issubclass(c, ex.CasadiAmError | ex.CasadiAmWarning) and c.__module__ == ex.__name__
    ]
    for cls in classes:
        err = samples.get(cls) or cls("a message")
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is cls and str(back) == str(err), cls
    assert pickle.loads(pickle.dumps(samples[ex.UnreachableError])).nearest_depth == 0.29


def test_the_citation_names_this_version():
    """CITATION.cff's version is the package's (one release, one citation)."""
    import re
    from pathlib import Path

    from casadi_am import __version__

    text = (Path(__file__).resolve().parents[1] / "CITATION.cff").read_text()
    assert re.search(r'^version: "([^"]+)"$', text, re.MULTILINE).group(1) == __version__
    assert "10.48550/arXiv.2509.10065" in text  # the paper it implements
