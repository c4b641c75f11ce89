import numpy as np
import pytest

from vscmg.core.linalg3 import inverse3, symmetric_eigenvalues3


def test_inverse_matches_numpy():
    rng = np.random.default_rng(50)
    for _ in range(200):
        A = rng.normal(size=(3, 3)) + 3 * np.eye(3)
        np.testing.assert_allclose(inverse3(A), np.linalg.inv(A), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("scale", [1e-6, 1.0, 1e7])
def test_symmetric_eigenvalues_match_numpy(scale):
    rng = np.random.default_rng(51)
    for _ in range(200):
        M = rng.normal(size=(3, 3))
        A = (M @ M.T) * scale
        np.testing.assert_allclose(symmetric_eigenvalues3(A), np.linalg.eigvalsh(A), rtol=1e-9,
                                   atol=1e-12 * np.abs(A).max())


def test_symmetric_eigenvalues_of_special_matrices():
    assert symmetric_eigenvalues3(np.diag([3.0, 1.0, 2.0])) == (1.0, 2.0, 3.0)
    low, mid, high = symmetric_eigenvalues3(np.ones((3, 3)))  # rank one
    assert low == pytest.approx(0.0, abs=1e-14) and mid == pytest.approx(0.0, abs=1e-14) and high == pytest.approx(3)
