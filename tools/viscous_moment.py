#!/usr/bin/env python3
"""The SPH viscous operator's second moment on a lattice whose rows slide past one another
(docs/BENCHMARKS.md, "Why the bias does not shrink with dx").

    /usr/bin/python3 tools/viscous_moment.py [--ratios 1.2,1.3,1.5,2.0] [--offsets 200]

The viscous term (V_i^2 + V_j^2) eta F_ij (u_i - u_j) / m_i, F = (1/r) dW/dr, gives d2u/dy2 exactly only when
M_yy = -sum_j V_j y_ij^2 F_ij = 1. For a square lattice (spacing 1) whose every row is offset by delta from the
one below, with V = 1 / sum W (the code's particle volume, sph/src/setup.cpp lattice_kernel_sum), this prints
M_yy with the rows in line, its range and mean over delta in [0, 1), and the same for M_xx. The kernel is the
2D cubic spline of sph/include/rbc/sph/kernel.hpp."""
import argparse
import math


def kernel(h):
    s = 10.0 / (7.0 * math.pi * h * h)

    def w(r):
        q = r / h
        return s * (1 - 1.5 * q * q + 0.75 * q ** 3) if q < 1 else (s * 0.25 * (2 - q) ** 3 if q < 2 else 0.0)

    def f(r):  # (1/r) dW/dr
        q = r / h
        return s / h ** 2 * (-3 + 2.25 * q) if q < 1 else (-0.75 * s / h * (2 - q) ** 2 / r if q < 2 else 0.0)

    return w, f


def moments(h, delta):
    """(M_yy, M_xx) at the origin of the sheared lattice, V from the unsheared lattice's kernel sum."""
    w, f = kernel(h)
    n = int(math.ceil(2 * h)) + 1
    volume = 1.0 / sum(w(math.hypot(i, j)) for i in range(-n, n + 1) for j in range(-n, n + 1))
    myy = mxx = 0.0
    for j in range(-n, n + 1):
        for i in range(-3 * n, 3 * n + 1):
            x = i + j * delta
            r = math.hypot(x, j)
            if r == 0.0 or r >= 2 * h:
                continue
            myy -= volume * j * j * f(r)
            mxx -= volume * x * x * f(r)
    return myy, mxx


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ratios", default="1.2,1.3,1.5,2.0", help="h/dx values, comma-separated")
    ap.add_argument("--offsets", type=int, default=200, help="row offsets sampled in [0, dx)")
    a = ap.parse_args(argv)
    print("| h/dx | M_yy, rows in line | M_yy over the offset | mean | M_xx over the offset | mean |")
    print("|---|---|---|---|---|---|")
    for ratio in (float(v) for v in a.ratios.split(",")):
        m = [moments(ratio, k / a.offsets) for k in range(a.offsets)]
        yy, xx = [v[0] for v in m], [v[1] for v in m]
        print(f"| {ratio:g} | {yy[0]:.5f} | {min(yy):.5f} … {max(yy):.5f} | {sum(yy) / len(yy):.5f} | "
              f"{min(xx):.5f} … {max(xx):.5f} | {sum(xx) / len(xx):.5f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
