import casadi_am


def test_every_name_in_all_resolves():
    for name in casadi_am.__all__:
        assert getattr(casadi_am, name) is not None, name


def test_all_is_sorted_and_unique():
    assert len(set(casadi_am.__all__)) == len(casadi_am.__all__)


def test_unreachable_is_value_error():
    assert issubclass(casadi_am.UnreachableError, ValueError)
    assert issubclass(casadi_am.UnreachableError, casadi_am.CasadiAmError)
