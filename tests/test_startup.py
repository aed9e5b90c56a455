"""Start-up: what `slosh-pin timeconst` imports, and the numpy eigen-condition numbers it uses instead of
scipy.linalg's left eigenvectors. (The start-up time itself is measured in benchmarks/bench_startup.py.)"""
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg

from slosh_pin.linear import condition_numbers

HEAVY = ("scipy", "matplotlib", "meshcat", "tqdm", "distributed", "dask", "mujoco", "zmq")


def test_timeconst_imports_nothing_heavy():
    code = ("import sys; from slosh_pin.cli import main; rc = main(['timeconst', 'triana_slug']); "
            f"print(rc, sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.splitlines()[-1] == "0 []"


@pytest.mark.parametrize("n, seed", [(4, 0), (12, 1), (30, 2)])
def test_condition_numbers_match_left_eigenvectors(n, seed):
    """kappa_k = 1 / |y_k^H x_k| from scipy's unit left and right eigenvectors equals the row norms of
    V^-1 (numpy's right eigenvectors V), and numpy's eigenvalues are LAPACK's same ones."""
    a = np.random.default_rng(seed).normal(size=(n, n))
    lam, left, right = scipy.linalg.eig(a, left=True, right=True)
    lam2, vec = np.linalg.eig(a)
    np.testing.assert_array_equal(lam, lam2)
    kappa = 1.0 / np.abs(np.einsum("ij,ij->j", np.conj(left), right))
    np.testing.assert_allclose(condition_numbers(vec), kappa, rtol=1e-10)


def test_condition_numbers_of_a_defective_matrix_are_huge():
    _, vec = np.linalg.eig(np.array([[1.0, 1.0], [0.0, 1.0]]))  # a Jordan block: one eigenvector
    assert np.all(condition_numbers(vec) > 1e12)
