"""The Python `particles` library's bootstrap filter on pddf's observation windows.

Same model as pddf's bootstrap configuration (benches/filter.rs): state (east, north,
heading offset); prior uniform on the starting square, offset N(0, sd_b); a random-walk
jitter of q m per step in position, the offset held (pddf's random walk moves only the
position); likelihood lambda * ln((1-eps) vM(r; kappa) + eps/2pi)
with r = z + b - atan2(E - e, N - n). Resampling: systematic at ESS < 50 %.

Usage: python peer_particles.py WINDOWS.csv PARTICLES
Prints one line: "particles: N particles x K windows in T s = X M particle-updates/s".
"""

import csv
import sys
import time

import numpy as np
import particles
from particles import distributions as dists
from particles import state_space_models as ssm
from scipy.special import i0e


def load(path):
    rows = list(csv.DictReader(open(path)))
    meta = {k: float(rows[0][k]) for k in ("lambda", "eps", "e0", "e1", "n0", "n1", "sd_b", "q_m")}
    cols = {k: np.array([float(r[k]) for r in rows]) for k in ("east_m", "north_m", "z_rad", "kappa")}
    return meta, cols


class VonMisesObs(dists.ProbDist):
    """Bearing z given particle states x (N, 3) seen from platform (pe, pn)."""

    def __init__(self, x, pe, pn, kappa, lam, eps):
        self.x, self.pe, self.pn, self.kappa, self.lam, self.eps = x, pe, pn, kappa, lam, eps

    def logpdf(self, z):
        az = np.arctan2(self.x[:, 0] - self.pe, self.x[:, 1] - self.pn)
        r = z + self.x[:, 2] - az
        vm = np.exp(self.kappa * (np.cos(r) - 1.0)) / (2.0 * np.pi * i0e(self.kappa))
        return self.lam * np.log((1.0 - self.eps) * vm + self.eps / (2.0 * np.pi))


class Bearings(ssm.StateSpaceModel):
    def PX0(self):
        m = self.meta
        return dists.IndepProd(
            dists.Uniform(m["e0"], m["e1"]), dists.Uniform(m["n0"], m["n1"]), dists.Normal(0.0, m["sd_b"])
        )

    def PX(self, t, xp):
        m = self.meta
        return dists.IndepProd(
            dists.Normal(xp[:, 0], m["q_m"]), dists.Normal(xp[:, 1], m["q_m"]), dists.Dirac(xp[:, 2])
        )

    def PY(self, t, xp, x):
        c, m = self.cols, self.meta
        return VonMisesObs(x, c["east_m"][t], c["north_m"][t], c["kappa"][t], m["lambda"], m["eps"])


def main():
    path, n = sys.argv[1], int(sys.argv[2])
    meta, cols = load(path)
    model = Bearings(meta=meta, cols=cols)
    fk = ssm.Bootstrap(ssm=model, data=cols["z_rad"])
    alg = particles.SMC(fk=fk, N=n, resampling="systematic", ESSrmin=0.5)
    t0 = time.perf_counter()
    alg.run()
    dt = time.perf_counter() - t0
    k = len(cols["z_rad"])
    x = alg.X
    w = alg.W
    print(
        f"particles: {n} particles x {k} windows in {dt:.2f} s = {n * k / dt / 1e6:.2f} M particle-updates/s; "
        f"estimate ({np.sum(w * x[:, 0]):.2f}, {np.sum(w * x[:, 1]):.2f}) m"
    )


if __name__ == "__main__":
    main()
