"""The artificial viscosity's passes over the particles outside the pair loop: the
velocities into the neighbour list's cell order before the force pass, and the power
of the viscous acceleration afterwards (toystar/effects/viscosity.py). Only a scene
with viscosity runs them."""

from numba import njit


@njit(cache=True)
def gather_velocities(perm, v, vx, vy, vz, avx, avy, avz):
    """vx[k] = v[perm[k], 0], ...; the viscous accelerations avx, ... zeroed, for the
    pass that sums them."""
    for k in range(perm.shape[0]):
        i = perm[k]
        vx[k] = v[i, 0]
        vy[k] = v[i, 1]
        vz[k] = v[i, 2]
        avx[k] = 0.0
        avy[k] = 0.0
        avz[k] = 0.0


@njit(cache=True)
def viscous_power(perm, m, v, avx, avy, avz):
    """sum_k m_k v_k . a_visc,k with m and a_visc in cell order and v in the state's:
    the rate at which the viscous force changes the kinetic energy (<= 0 for the
    velocities it was computed with)."""
    s = 0.0
    for k in range(perm.shape[0]):
        i = perm[k]
        s += m[k] * (v[i, 0] * avx[k] + v[i, 1] * avy[k] + v[i, 2] * avz[k])
    return s
