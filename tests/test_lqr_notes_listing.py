"""ERRATA E16: the section 6 listing's two type-dependent lines, on the numpy installed here."""

import warnings

import numpy as np
import pytest

K_ROW = [10.0000, 45.9539, 105.5881]


def _state():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        return np.matrix([[0.1], [0.2], [0.3]])


def _matrix_gain():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        return np.matrix([K_ROW])


@pytest.mark.parametrize("make_K", [_matrix_gain, lambda: np.array([K_ROW]), lambda: np.array(K_ROW)],
                         ids=["np.matrix", "2-D ndarray", "1-D ndarray"])
def test_the_product_is_a_1x1_matrix_whatever_K_is(make_K):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PendingDeprecationWarning)
        prod = make_K() * _state()
    assert isinstance(prod, np.matrix) and prod.shape == (1, 1)
    numpy_major_minor = tuple(int(x) for x in np.__version__.split(".")[:2])
    if numpy_major_minor >= (2, 4):
        with pytest.raises(TypeError):
            float(prod)                                   # an error from numpy 2.4 (release notes) ...
    elif numpy_major_minor >= (1, 25):
        with pytest.warns(DeprecationWarning):
            float(prod)                                   # ... deprecated from 1.25
    assert prod.item() == pytest.approx(np.dot(K_ROW, [0.1, 0.2, 0.3]))


def test_the_K00_test_fails_only_for_a_matrix_gain():
    with pytest.raises(ValueError, match="ambiguous"):
        if _matrix_gain()[0][0] != 0.0:                   # matrix indexing keeps 2-D: K[0][0] is the row
            pass
    assert np.array([K_ROW])[0][0] == 10.0                # a 2-D ndarray gives the scalar
    with pytest.raises(IndexError):
        np.array(K_ROW)[0][0]
    assert _matrix_gain()[0, 0] == 10.0                   # the fix
