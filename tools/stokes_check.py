#!/usr/bin/env python3
"""A third estimate of the plasma flux through a stenosed channel: neither
SPH's nor IB's (issue #15, item 1).

Steady Stokes flow in the periodic, mirror-symmetric channel of a case file,
driven by the case's body force G, solved here by a method neither solver
uses: the streamfunction-vorticity form on a wall-fitted grid,

    x = xi,  y = eta Y(xi),  0 <= eta <= 1  (the half channel, Y the wall),

second-order central differences (the mapped Laplacian with its mixed and
first-derivative terms), psi = 0 and omega = 0 on the centreline, psi = Q/2
and d(psi)/d(eta) = 0 (no slip) on the wall, one sparse direct solve. The
wall is built here from the case's segment lengths and arc radii, as
MODEL.md defines it (lines and two tangent arcs per transition), not by the
project's geometry code.

For a unit flux Q the solve gives the pressure drop over one period from the
centreline momentum balance dp/dx = -mu d(omega)/dy. A body force G is a
pressure drop G L over the period, so Q_G = G L / (dp per unit flux), and the
mean velocity u_mean = Q_G L / area. The same is done at several grids, with
Richardson extrapolation, and by lubrication theory (dp/dx = 12 mu q / h^3
locally), which the slopes of the arcs (up to 0.95) make only approximate.

    /usr/bin/python3 tools/stokes_check.py cases/stenosis_45um_plasma.toml [--levels 3] [--nx 450 --ny 50]

Prints a table and, with --json FILE, writes it. A straight channel is
checked against Poiseuille's flux first (the solver's own test).
"""

import argparse
import json
import math
import sys
import time
import tomllib

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

UNITS = {"m": 1.0, "um": 1e-6, "mm": 1e-3, "nm": 1e-9, "Pa s": 1.0, "mPa s": 1e-3, "Pa/m": 1.0, "Pa/um": 1e6,
         "kg/m^3": 1.0}


def quantity(table, key, default=None, where=""):
    """A case quantity in SI: a bare number, or a string "value unit"."""
    if key not in table:
        if default is None:
            sys.exit(f"stokes_check: {where}: key '{key}' is missing")
        return default
    v = table[key]
    if isinstance(v, (int, float)):
        return float(v)
    parts = str(v).strip().split(None, 1)
    try:
        number = float(parts[0])
    except ValueError:
        sys.exit(f"stokes_check: {where}: key '{key}' = {v!r}: expected a number and a unit")
    unit = parts[1].strip() if len(parts) > 1 else "m"
    if unit not in UNITS:
        sys.exit(f"stokes_check: {where}: key '{key}' = {v!r}: unit '{unit}' not one of {sorted(UNITS)}")
    return number * UNITS[unit]


class Wall:
    """The upper wall y = Y(x) of MODEL.md's stenosis, with Y' and Y''."""

    def __init__(self, case_path):
        with open(case_path, "rb") as f:
            c = tomllib.load(f)
        g = c.get("geometry", {})
        where = f"{case_path} [geometry]"
        self.length = quantity(g, "length", where=where)
        h1 = quantity(g, "height_inlet", where=where)
        self.pieces = []  # (x0, x1, kind, a, b): line y = a; arc centre (a, b), radius r, kind +-1
        if g.get("shape", "stenosis") == "straight":
            self.pieces.append((0.0, self.length, "line", 0.5 * h1, 0.0, 0.0))
        else:
            h2 = quantity(g, "height_outlet", h1, where)
            if abs(h2 - h1) > 1e-12:
                sys.exit(f"stokes_check: {where}: height_outlet must equal height_inlet (a periodic channel)")
            l1, l2, l3, l4 = (quantity(g, k, where=where) for k in ("l1", "l2", "l3", "l4"))
            if "throat_height" in g:
                sys.exit(f"stokes_check: {where}: give the arc radii r1..r4, not geometry.throat_height")
            r = [quantity(g, k, where=where) for k in ("r1", "r2", "r3", "r4")]
            lt = 0.5 * (self.length - l1 - l2 - l3 - l4)
            alpha_in = math.asin(lt / (r[0] + r[1]))
            alpha_out = math.asin(lt / (r[2] + r[3]))
            h3 = h1 - 2.0 * (r[0] + r[1]) * (1.0 - math.cos(alpha_in))
            xa = l1 + l2
            xt0, xt1 = xa + lt, xa + lt + l3
            xe = xt1 + lt
            self.pieces += [
                (0.0, xa, "line", 0.5 * h1, 0.0, 0.0),
                (xa, xa + r[0] * math.sin(alpha_in), "below", xa, 0.5 * h1 - r[0], r[0]),
                (xa + r[0] * math.sin(alpha_in), xt0, "above", xt0, 0.5 * h3 + r[1], r[1]),
                (xt0, xt1, "line", 0.5 * h3, 0.0, 0.0),
                (xt1, xt1 + r[2] * math.sin(alpha_out), "above", xt1, 0.5 * h3 + r[2], r[2]),
                (xt1 + r[2] * math.sin(alpha_out), xe, "below", xe, 0.5 * h1 - r[3], r[3]),
                (xe, self.length, "line", 0.5 * h1, 0.0, 0.0),
            ]
        f = c.get("fluid", {})
        self.viscosity = quantity(f, "viscosity", 1e-3, f"{case_path} [fluid]")
        d = c.get("driving", {})
        self.gradient = quantity(d, "pressure_gradient", where=f"{case_path} [driving]")

    def __call__(self, x):
        """Y, Y', Y'' at the points x (arrays)."""
        x = np.asarray(x, dtype=float)
        y, y1, y2 = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
        for x0, x1, kind, a, b, r in self.pieces:
            m = (x >= x0) & (x <= x1)
            if kind == "line":
                y[m], y1[m], y2[m] = a, 0.0, 0.0
                continue
            dx = x[m] - a
            s = np.sqrt(np.maximum(r * r - dx * dx, 0.0))
            sign = 1.0 if kind == "below" else -1.0  # centre below the wall: the upper half of the circle
            y[m] = b + sign * s
            y1[m] = -sign * dx / s
            y2[m] = -sign * r * r / s**3
        return y, y1, y2


def solve(wall, nx, ny):
    """Pressure drop per unit flux, the centreline velocity and the area, on an nx by ny grid."""
    # Lengths in units of the inlet's half height: the matrix's entries are
    # then of one size (in metres they span 20 orders and the LU's pivoting fails).
    ell = float(np.max(wall(np.linspace(0.0, wall.length, 1001))[0]))
    L = wall.length / ell
    dxi, deta = L / nx, 1.0 / ny
    xi = dxi * np.arange(nx)
    Y, Y1, _ = wall(xi * ell)
    # Y'' jumps where an arc meets a line or the next arc, and grid points fall
    # on those joints: take the mean of its two sides there.
    eps = 1e-9 * wall.length
    Y2 = 0.5 * (wall(xi * ell - eps)[2] + wall(xi * ell + eps)[2])
    Y, Y2 = Y / ell, Y2 * ell
    eta = deta * np.arange(ny + 1)
    npsi = (ny - 1) * nx  # psi at j = 1..ny-1
    nw = (ny - 1) * nx  # omega at j = 1..ny-1
    # unknowns: psi(i, j) j=1..ny-1, then omega(i, j) j=1..ny (the wall's omega last row)

    def ip(i, j):
        return (j - 1) * nx + (i % nx)

    def iw(i, j):
        return npsi + (j - 1) * nx + (i % nx)

    n = npsi + nw + nx
    rows, cols, vals = [], [], []
    rhs = np.zeros(n)
    psi_wall = 0.5  # Q = 1 m^2/s through the whole channel

    def laplacian(i, j):
        """(column kind, i, j, coefficient) of the mapped Laplacian at (i, j)."""
        e = eta[j]
        a = -e * Y1[i] / Y[i]
        a_xi = -e * (Y2[i] / Y[i] - (Y1[i] / Y[i]) ** 2)
        a_eta = -Y1[i] / Y[i]
        c_ee = a * a + 1.0 / Y[i] ** 2
        c_e = a_xi + a * a_eta
        out = [
            (i - 1, j, 1.0 / dxi**2),
            (i + 1, j, 1.0 / dxi**2),
            (i, j, -2.0 / dxi**2 - 2.0 * c_ee / deta**2),
            (i, j - 1, c_ee / deta**2 - c_e / (2 * deta)),
            (i, j + 1, c_ee / deta**2 + c_e / (2 * deta)),
        ]
        m = 2.0 * a / (4.0 * dxi * deta)
        out += [(i + 1, j + 1, m), (i - 1, j - 1, m), (i + 1, j - 1, -m), (i - 1, j + 1, -m)]
        return out

    eq = 0
    for j in range(1, ny):
        for i in range(nx):
            # L psi + omega = 0
            for ii, jj, c in laplacian(i, j):
                if jj == 0:
                    continue  # psi = 0 on the centreline
                if jj == ny:
                    rhs[eq] -= c * psi_wall
                    continue
                rows.append(eq), cols.append(ip(ii, jj)), vals.append(c)
            rows.append(eq), cols.append(iw(i, j)), vals.append(1.0)
            eq += 1
    for j in range(1, ny):
        for i in range(nx):
            # L omega = 0 (omega = 0 on the centreline)
            for ii, jj, c in laplacian(i, j):
                if jj == 0:
                    continue
                rows.append(eq), cols.append(iw(ii, jj)), vals.append(c)
            eq += 1
    for i in range(nx):
        # no slip: d(psi)/d(eta) = 0 at the wall, one-sided third order
        # (exact for the cubic of a Poiseuille profile)
        k = 1.0 / deta**2  # the row scaled as the others
        rhs[eq] -= k * 11.0 * psi_wall
        rows += [eq, eq, eq]
        cols += [ip(i, ny - 1), ip(i, ny - 2), ip(i, ny - 3)]
        vals += [-18.0 * k, 9.0 * k, -2.0 * k]
        eq += 1
    assert eq == n
    A = sp.csr_matrix((vals, (rows, cols)), shape=(n, n))
    x = spla.spsolve(A.tocsc(), rhs)
    psi = np.zeros((ny + 1, nx))
    psi[1:ny] = x[:npsi].reshape(ny - 1, nx)
    psi[ny] = psi_wall
    omega1, omega2 = x[npsi:npsi + nx], x[npsi + nx:npsi + 2 * nx]  # omega at j = 1, 2
    # d/d(eta) at the centreline of a function odd in eta, fourth order
    def d_odd(f1, f2):
        return (8.0 * f1 - f2) / (6.0 * deta)
    # dp/dx on the centreline = -mu omega_y = -mu omega_eta / Y
    dpdx = -wall.viscosity * d_odd(omega1, omega2) / Y
    drop = -np.sum(dpdx) * dxi / ell**2  # p(0) - p(L) for Q = 1 m^2/s, in Pa
    u_centre = d_odd(psi[1], psi[2]) / (Y * ell)  # m/s for Q = 1 m^2/s
    area = 2.0 * np.sum(Y) * dxi * ell**2
    return drop, u_centre, area, xi * ell


def lubrication(wall, nx=200000):
    xi = wall.length * (np.arange(nx) + 0.5) / nx
    Y, _, _ = wall(xi)
    h = 2.0 * Y
    drop = np.sum(12.0 * wall.viscosity / h**3) * wall.length / nx  # per unit flux
    area = np.sum(h) * wall.length / nx
    q = wall.gradient * wall.length / drop
    return q * wall.length / area, q


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", help="case file (TOML): geometry, fluid.viscosity, driving.pressure_gradient")
    ap.add_argument("--nx", type=int, default=450, help="coarsest grid along the channel")
    ap.add_argument("--ny", type=int, default=40, help="coarsest grid across the half channel")
    ap.add_argument("--levels", type=int, default=3, help="grids, each twice as fine as the last")
    ap.add_argument("--json", help="write the table here")
    a = ap.parse_args()

    # The solver's own check: Poiseuille in a straight channel, flux G h^3 / (12 mu).
    class Straight:
        length, viscosity, gradient = 10e-6, 1e-3, 1e7
        pieces = [(0.0, 10e-6, "line", 4.9e-6, 0.0, 0.0)]
        __call__ = Wall.__call__

    st = Straight()
    drop, _, area, _ = solve(st, 40, 16)
    q_exact = st.gradient * (9.8e-6) ** 3 / (12 * st.viscosity)
    q = st.gradient * st.length / drop
    if abs(q / q_exact - 1.0) > 1e-9:
        sys.exit(f"stokes_check: the straight channel's flux is {q:.9g}, Poiseuille's {q_exact:.9g}")
    print(f"straight channel: flux {q:.9g} m^2/s, Poiseuille {q_exact:.9g} (relative {q / q_exact - 1:+.1e})")

    wall = Wall(a.case)
    # The wall's curvature jumps where its pieces meet. Central differences of
    # the mapped Laplacian across such a jump are first order unless the joint
    # is a grid point: with joints between points u_mean was 0.04-0.1 % off
    # and did not settle (study A, nx 400 / 440 / 800), on them it agrees to
    # 1e-5 over three grids. So nx is raised until every joint is a point.
    joints = sorted({p[0] for p in wall.pieces} | {p[1] for p in wall.pieces})

    def aligned(nx):
        d = wall.length / nx
        return all(abs(x / d - round(x / d)) < 1e-6 for x in joints)

    nx0 = next((n for n in range(a.nx, 8 * a.nx) if aligned(n)), None)
    if nx0 is None:
        sys.exit(f"stokes_check: {a.case}: no grid of {a.nx} to {8 * a.nx} points along the channel puts every "
                 f"joint of the wall on a point (joints at {[round(x * 1e6, 4) for x in joints]} um)")
    if nx0 != a.nx:
        print(f"--nx {a.nx} raised to {nx0}, the first that puts every joint of the wall on a grid point")
    rows = []
    for k in range(a.levels):
        nx, ny = nx0 * 2**k, a.ny * 2**k
        t0 = time.time()
        drop, u_c, area, xi = solve(wall, nx, ny)
        q = wall.gradient * wall.length / drop
        u_mean = q * wall.length / area
        u_max = float(np.max(u_c)) * q
        rows.append({"nx": nx, "ny": ny, "u_mean_mps": u_mean, "u_max_mps": u_max, "seconds": time.time() - t0})
        print(f"grid {nx:5d} x {ny:4d}: u_mean {u_mean:.7f} m/s, centreline u_max {u_max:.7f} m/s "
              f"({time.time() - t0:.1f} s)")
    out = {"case": a.case, "grids": rows}
    if len(rows) >= 3:
        u = [r["u_mean_mps"] for r in rows[-3:]]
        d1, d2 = u[1] - u[0], u[2] - u[1]
        if d1 != 0.0 and d2 / d1 > 0.0:
            ratio = d2 / d1
            order = -math.log2(ratio)
            extrap = u[2] + d2 * ratio / (1.0 - ratio)
            out.update({"observed_order": order, "u_mean_extrapolated_mps": extrap})
            print(f"observed order {order:.2f}; extrapolated u_mean {extrap:.7f} m/s "
                  f"(finest grid {u[2] - extrap:+.2e} from it)")
    u_lub, _ = lubrication(wall)
    out["u_mean_lubrication_mps"] = u_lub
    print(f"lubrication theory: u_mean {u_lub:.7f} m/s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
