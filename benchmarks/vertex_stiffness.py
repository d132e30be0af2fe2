"""Where the flowing state's stiffness sits: the spectral radius an IMEX step would leave.

A startup at ``p0 = 3.8`` (seed ``--seed``, ``gd = --rate``) is run to strain ``--strain``
with the default scheme; there the velocity Jacobian ``J`` (``2 N_v x 2 N_v``) is formed by
central differences of the forces (``2 N_v`` pairs of evaluations: about 30 s at 1024
cells) and its spectral radius ``rho`` computed from the eigenvalues of its symmetric part
(the affine shear term is the only asymmetric one, of size ``gd``).

The stiff modes are the transverse motions of short edges: an edge ``(i, j)`` of length
``l``, with ``T`` the summed line tension of its two cells, pulls its ends with ``+-T u``
(``u`` its unit vector), whose derivative ``T (I - u u^T) / l`` grows as the edge shrinks.
For each threshold ``l_s`` in ``--thresholds`` the script subtracts those terms of the
shortest edges (a matching: an edge sharing a vertex with a shorter one already taken is
left explicit), as an implicit-explicit step would integrate them implicitly (with ``T``
frozen over the step), and prints ``rho`` of the rest, with the RKC stage counts the two
would need at steps of ``--steps`` time units (``s = 1 + floor(sqrt(1 + 1.54 h 1.2 rho))``).

Usage::

    python benchmarks/vertex_stiffness.py --cells 1024 --strain 1.2
"""

from __future__ import annotations

import argparse

import numpy as np


def flowing_system(n_cells: int, seed: int, rate: float, strain: float):
    """The system after a startup to ``strain``."""
    from rheoframe.models.vertex import VertexModel
    from rheoframe.models.vertex.run import run_shear

    system = VertexModel(3.8, n_cells=n_cells, seed=seed, scheme="rkc").system()
    run_shear(system, rate, np.array([0.0, strain / rate]), {})
    return system


def velocity_jacobian(system, rate: float, eps: float = 1e-6) -> np.ndarray:
    """Central-difference Jacobian of ``v = F / zeta + gd y x_hat``, (2 N_v, 2 N_v)."""
    pos = system.tissue.positions
    x0 = pos.copy()

    def velocity(x):
        pos[:] = x
        system.compute()
        v = system.force / system.parameters.zeta
        v[:, 0] += rate * x[:, 1]
        return v.ravel()

    jac = np.empty((x0.size, x0.size))
    for k in range(x0.size):
        plus, minus = x0.copy(), x0.copy()
        plus.flat[k] += eps
        minus.flat[k] -= eps
        jac[:, k] = (velocity(plus) - velocity(minus)) / (2 * eps)
    pos[:] = x0
    system.compute()
    return jac


def edges(system) -> list[tuple[float, int, int, np.ndarray, float]]:
    """Every edge as ``(length, i, j, unit vector i -> j, summed tension)``, shortest first."""
    from rheoframe.models.vertex.box import cell_at
    from rheoframe.models.vertex.geometry import min_image

    mesh, targets, t = system.mesh, system.targets, system.tissue
    box = cell_at(t.lattice, t.strain)
    tension = targets.k_perimeter * (system.work.perimeter - targets.perimeter0)
    out = []
    for i in range(mesh.vertex_neighbors.shape[0]):
        for j in mesh.vertex_neighbors[i]:
            if j > i:
                dx, dy = min_image(mesh.pos[j, 0] - mesh.pos[i, 0],
                                   mesh.pos[j, 1] - mesh.pos[i, 1], box)  # fmt: skip
                length = float(np.hypot(dx, dy))
                cells = set(mesh.vertex_cells[i]) & set(mesh.vertex_cells[j])
                out.append((length, i, int(j), np.array([dx, dy]) / length,
                            float(sum(tension[c] for c in cells if c >= 0))))  # fmt: skip
    return sorted(out, key=lambda e: e[0])


def implicit_part(jac_shape, edge_list, threshold: float) -> tuple[np.ndarray, int]:
    """Jacobian of the transverse tension terms of a matching of the edges below
    ``threshold``, and how many edges it holds."""
    part, used = np.zeros(jac_shape), set()
    for length, i, j, u, tension in edge_list:
        if length >= threshold:
            break
        if i in used or j in used:
            continue
        used |= {i, j}
        block = tension * (np.eye(2) - np.outer(u, u)) / length
        a, b = slice(2 * i, 2 * i + 2), slice(2 * j, 2 * j + 2)
        part[a, a] -= block
        part[b, b] -= block
        part[a, b] += block
        part[b, a] += block
    return part, len(used) // 2


def main() -> None:
    from rheoframe.models.vertex.rkc import rkc_stages

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=256)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rate", type=float, default=1e-3)
    parser.add_argument("--strain", type=float, default=1.2)
    parser.add_argument("--thresholds", type=float, nargs="+", default=[0.03, 0.05, 0.1, 0.2])
    parser.add_argument("--steps", type=float, nargs="+", default=[0.18, 0.28, 0.5])
    args = parser.parse_args()

    system = flowing_system(args.cells, args.seed, args.rate, args.strain)
    jac = velocity_jacobian(system, args.rate)
    edge_list = edges(system)

    def rho(matrix):
        return float(np.abs(np.linalg.eigvalsh(0.5 * (matrix + matrix.T))).max())

    def stages(r):
        return " ".join(f"{rkc_stages(h, 1.2 * r):>3}" for h in args.steps)

    full = rho(jac)
    print(f"{args.cells} cells, p0 = 3.8, seed {args.seed}, gd = {args.rate:g}, strain "
          f"{args.strain:g}: {len(edge_list)} edges, shortest "
          + ", ".join(f"{e[0]:.4f}" for e in edge_list[:4]))
    print(f"{'implicit':>18} {'edges':>6} {'rho':>7}  stages at h = "
          + " ".join(f"{h:g}" for h in args.steps))
    print(f"{'none':>18} {0:>6} {full:>7.1f}  {stages(full)}")
    for threshold in args.thresholds:
        part, count = implicit_part(jac.shape, edge_list, threshold)
        rest = rho(jac - part)
        print(f"{'edges < ' + format(threshold, 'g'):>18} {count:>6} {rest:>7.1f}  {stages(rest)}")


if __name__ == "__main__":
    main()
