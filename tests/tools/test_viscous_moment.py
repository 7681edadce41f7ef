"""tools/viscous_moment.py: the viscous operator's second moment on a lattice whose rows slide
(docs/BENCHMARKS.md, "Why the bias does not shrink with dx")."""

import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.environ["RBC_SOURCE_DIR"], "tools"))
from viscous_moment import kernel, moments  # noqa: E402


def test_the_kernel_is_normalised_and_its_gradient_factor_is_its_derivative():
    w, f = kernel(1.5)
    # ∫ W dA = 1 (a ring sum) and F = (1/r) dW/dr by central differences
    n, rmax = 20000, 3.0
    integral = sum(2 * 3.141592653589793 * ((k + 0.5) * rmax / n) * w((k + 0.5) * rmax / n) * rmax / n for k in range(n))
    assert integral == pytest.approx(1.0, abs=1e-6)
    for r in (0.3, 1.2, 1.7, 2.6):
        assert f(r) == pytest.approx((w(r + 1e-6) - w(r - 1e-6)) / 2e-6 / r, rel=1e-6)


def test_the_rows_in_line_give_the_square_lattice_moment_in_both_directions():
    yy, xx = moments(1.5, 0.0)
    assert yy == pytest.approx(xx, rel=1e-12)
    assert yy == pytest.approx(1.00327, abs=1e-5)


def test_the_moment_is_the_same_for_an_offset_and_its_mirror():
    for d in (0.1, 0.25, 0.4):
        assert moments(1.5, d)[0] == pytest.approx(moments(1.5, 1.0 - d)[0], rel=1e-12)


def test_a_wider_kernel_has_a_smaller_error():
    mean = [sum(moments(ratio, k / 40)[0] for k in range(40)) / 40 for ratio in (1.5, 2.0)]
    assert abs(mean[1] - 1.0) < abs(mean[0] - 1.0) < 2e-3
