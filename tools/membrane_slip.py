#!/usr/bin/env python3
"""How far SPH's membrane nodes slip against the fluid around them
(docs/BENCHMARKS.md section 17, part 5).

usage: membrane_slip.py RUN DX_M [LENGTH_M]
  RUN: an SPH run with particle fields (output.fields = true), DX_M its
  spacing in m (h = 1.5 dx), LENGTH_M the periodic length (default the CI
  case's 19.7 um). For every other snapshot after the first it prints, per
  node: the Shepard mean u_f of the fluid velocity (plasma and cytoplasm)
  within the kernel's support; the normal slip (v_node - u_f) . n against the
  fluid's normal deformation speed (u_f - mean node velocity) . n (RMS of
  both, and the regression coefficient of one on the other); and the nodes'
  RMS deviation from u_f beside the same measure for the fluid particles
  within h of a node (each against its neighbours without itself: the noise
  floor of the interpolation).
"""
import glob
import sys

import h5py
import numpy as np


def main(run, dx, length):
    h = 1.5 * dx

    def kernel(r):
        q = r / h
        return 10 / (7 * np.pi * h * h) * np.where(q < 1, 1 - 1.5 * q * q + 0.75 * q ** 3,
                                                   np.where(q < 2, 0.25 * (2 - q) ** 3, 0))

    def shepard(x, v, points, pool, exclude=None):
        out = []
        for a, p in enumerate(points):
            r = x[pool] - p
            r[:, 0] -= length * np.round(r[:, 0] / length)
            dist = np.linalg.norm(r, axis=1)
            sel = dist < 2 * h
            if exclude is not None:
                sel &= pool != exclude[a]
            w = kernel(dist[sel])
            out.append((w[:, None] * v[pool[sel]]).sum(0) / w.sum())
        return np.array(out)

    for f in sorted(glob.glob(run + "/fields_0*.h5"))[2::2]:
        with h5py.File(f) as F:
            x = F["position"][:, :2]
            v = F["velocity"][:, :2]
            kind = F["kind"][:]
            ids = F["id"][:]
        mem = np.where(kind == 2)[0]
        mem = mem[np.argsort(ids[mem])]
        fluid = np.where(kind <= 1)[0]
        xm, vm = x[mem], v[mem]
        t = np.roll(xm, -1, 0) - np.roll(xm, 1, 0)
        t[:, 0] -= length * np.round(t[:, 0] / length)
        t /= np.linalg.norm(t, axis=1)[:, None]
        n = np.stack([t[:, 1], -t[:, 0]], 1)
        uf = shepard(x, v, xm, fluid)
        slip = ((vm - uf) * n).sum(1)
        deform = ((uf - vm.mean(0)) * n).sum(1)
        coef = np.dot(slip, deform) / np.dot(deform, deform)
        d = np.array([np.min(np.hypot(*(np.stack([(xm[:, 0] - x[i, 0]) - length * np.round((xm[:, 0] - x[i, 0]) / length),
                                                  xm[:, 1] - x[i, 1]]))) ) for i in fluid])
        near = fluid[d < h]
        floor = np.sqrt(np.mean(np.sum((v[near] - shepard(x, v, x[near], fluid, exclude=near)) ** 2, 1)))
        nodes = np.sqrt(np.mean(np.sum((vm - uf) ** 2, 1)))
        print(f"{f.split('/')[-1]}: normal deformation speed RMS {np.sqrt(np.mean(deform ** 2)):.4f} m/s, "
              f"normal slip RMS {np.sqrt(np.mean(slip ** 2)):.4f} m/s, slip = {coef:.3f} x deformation speed; "
              f"node deviation RMS {nodes:.4f} m/s against the fluid's own {floor:.4f} ({nodes / floor:.1f}x)")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    main(sys.argv[1], float(sys.argv[2]), float(sys.argv[3]) if len(sys.argv) > 3 else 19.7e-6)
