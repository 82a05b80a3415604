"""TEMPORARY private stand-in for lidar2d.slam.pose_graph.PoseGraph (owned by the `data`
branch), used only until that lands. Same API; scipy-based Gauss-Newton. Remove before finishing."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class _Result:
    initial_error: float
    final_error: float
    iterations: int
    converged: bool


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


class PoseGraph:
    def __init__(self) -> None:
        self._x: list[np.ndarray] = []
        self._edges: dict[int, tuple] = {}
        self._next = 0
        self._fixed = {0}

    def add_node(self, pose) -> int:
        self._x.append(np.array(pose, dtype=float))
        return len(self._x) - 1

    def add_edge(self, i, j, meas, information, kind="odometry") -> int:
        e = self._next
        self._next += 1
        self._edges[e] = (int(i), int(j), np.array(meas, float), np.array(information, float), kind)
        return e

    def remove_edge(self, e) -> None:
        del self._edges[e]

    def fix(self, i) -> None:
        self._fixed.add(int(i))

    def poses(self) -> np.ndarray:
        return np.array(self._x).reshape(-1, 3)

    def _errors(self, x):
        out = []
        for _, (i, j, z, om, _) in self._edges.items():
            ci, si = np.cos(x[i, 2]), np.sin(x[i, 2])
            d = x[j, :2] - x[i, :2]
            loc = np.array([ci * d[0] + si * d[1], -si * d[0] + ci * d[1]])
            cz, sz = np.cos(z[2]), np.sin(z[2])
            dl = loc - z[:2]
            e = np.array([cz * dl[0] + sz * dl[1], -sz * dl[0] + cz * dl[1], _wrap(x[j, 2] - x[i, 2] - z[2])])
            out.append(e @ om @ e)
        return np.array(out)

    def edge_errors(self):
        return self._errors(self.poses())

    def optimize(self, max_iterations=20, robust_kernel=None, kernel_width=1.0):
        import scipy.sparse as sp
        import scipy.sparse.linalg as spl

        x = self.poses().copy()
        n = x.shape[0]

        def total(x):
            chi = self._errors(x)
            if robust_kernel == "cauchy":
                return float(np.sum(kernel_width**2 * np.log1p(chi / kernel_width**2)))
            if robust_kernel == "huber":
                r = np.sqrt(chi)
                return float(np.sum(np.where(r <= kernel_width, chi, 2 * kernel_width * r - kernel_width**2)))
            return float(np.sum(chi))

        init = total(x)
        it = 0
        conv = False
        for it in range(1, max_iterations + 1):
            rows, cols, vals = [], [], []
            b = np.zeros(3 * n)
            for _, (i, j, z, om, _) in self._edges.items():
                ci, si = np.cos(x[i, 2]), np.sin(x[i, 2])
                Ri = np.array([[ci, -si], [si, ci]])
                dRi = np.array([[-si, -ci], [ci, -si]])
                cz, sz = np.cos(z[2]), np.sin(z[2])
                Rz = np.array([[cz, -sz], [sz, cz]])
                d = x[j, :2] - x[i, :2]
                e = np.concatenate([Rz.T @ (Ri.T @ d - z[:2]), [_wrap(x[j, 2] - x[i, 2] - z[2])]])
                A = np.zeros((3, 3))
                B = np.zeros((3, 3))
                A[:2, :2] = -Rz.T @ Ri.T
                A[:2, 2] = Rz.T @ dRi.T @ d
                A[2, 2] = -1
                B[:2, :2] = Rz.T @ Ri.T
                B[2, 2] = 1
                chi = e @ om @ e
                w = 1.0
                if robust_kernel == "cauchy":
                    w = 1.0 / (1.0 + chi / kernel_width**2)
                elif robust_kernel == "huber":
                    r = np.sqrt(chi)
                    w = 1.0 if r <= kernel_width else kernel_width / r
                omw = om * w
                for (a, Ja) in ((i, A), (j, B)):
                    b[3 * a : 3 * a + 3] += Ja.T @ omw @ e
                    for (c, Jc) in ((i, A), (j, B)):
                        blk = Ja.T @ omw @ Jc
                        r_, c_ = np.meshgrid(np.arange(3 * a, 3 * a + 3), np.arange(3 * c, 3 * c + 3), indexing="ij")
                        rows.append(r_.ravel()); cols.append(c_.ravel()); vals.append(blk.ravel())
            for f in self._fixed:
                idx = np.arange(3 * f, 3 * f + 3)
                rows.append(idx); cols.append(idx); vals.append(np.full(3, 1e12))
            H = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(3 * n, 3 * n))
            H = H + sp.identity(3 * n) * 1e-9
            dx = spl.spsolve(H, -b).reshape(n, 3)
            x += dx
            x[:, 2] = _wrap(x[:, 2])
            if np.max(np.abs(dx)) < 1e-6:
                conv = True
                break
        for k in range(n):
            self._x[k] = x[k].copy()
        return _Result(init, total(x), it, conv)

    def write_g2o(self, path) -> None:
        with open(path, "w") as fh:
            for k, p in enumerate(self._x):
                fh.write(f"VERTEX_SE2 {k} {p[0]:.9g} {p[1]:.9g} {p[2]:.9g}\n")
            for _, (i, j, z, om, _) in self._edges.items():
                u = [om[0, 0], om[0, 1], om[0, 2], om[1, 1], om[1, 2], om[2, 2]]
                fh.write(f"EDGE_SE2 {i} {j} {z[0]:.9g} {z[1]:.9g} {z[2]:.9g} " + " ".join(f"{v:.9g}" for v in u) + "\n")
