"""Small 3-vector and quaternion helpers on scalar tuples (no allocation in hot loops).

Quaternions are (w, x, y, z), Hamilton product, body->world: R(q) v = q (0,v) q^-1.
"""
import math

from numba import njit


@njit(cache=True)
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@njit(cache=True)
def norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


@njit(cache=True)
def scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s)


@njit(cache=True)
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def qmul(a, b):
    """Hamilton product a (x) b."""
    return (a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
            a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
            a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
            a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


@njit(cache=True)
def qconj(a):
    return (a[0], -a[1], -a[2], -a[3])


@njit(cache=True, inline="always")
def rotation_matrix(w, x, y, z):
    """R(q) of a unit quaternion q = (w, x, y, z) (body -> world), row by row (docs/model.md §3)."""
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))


@njit(cache=True)
def qrotate(q, v):
    """R(q) v for a unit quaternion (body -> world)."""
    w, x, y, z = q
    return ((1.0 - 2.0 * (y * y + z * z)) * v[0] + 2.0 * (x * y - w * z) * v[1]
            + 2.0 * (x * z + w * y) * v[2],
            2.0 * (x * y + w * z) * v[0] + (1.0 - 2.0 * (x * x + z * z)) * v[1]
            + 2.0 * (y * z - w * x) * v[2],
            2.0 * (x * z - w * y) * v[0] + 2.0 * (y * z + w * x) * v[1]
            + (1.0 - 2.0 * (x * x + y * y)) * v[2])


@njit(cache=True)
def qrotate_inv(q, v):
    """R(q)^T v (world -> body)."""
    w, x, y, z = q
    return ((1.0 - 2.0 * (y * y + z * z)) * v[0] + 2.0 * (x * y + w * z) * v[1]
            + 2.0 * (x * z - w * y) * v[2],
            2.0 * (x * y - w * z) * v[0] + (1.0 - 2.0 * (x * x + z * z)) * v[1]
            + 2.0 * (y * z + w * x) * v[2],
            2.0 * (x * z + w * y) * v[0] + 2.0 * (y * z - w * x) * v[1]
            + (1.0 - 2.0 * (x * x + y * y)) * v[2])


@njit(cache=True)
def shortest_arc_from_z(u):
    """Unit quaternion rotating the z axis onto the unit vector u (docs/model.md §3 qm)."""
    if u[0] == 0.0 and u[1] == 0.0 and u[2] < 0.0:
        return (0.0, 1.0, 0.0, 0.0)
    # (1 + z.u, z x u) normalised; z x u = (-uy, ux, 0)
    w = 1.0 + u[2]
    inv = 1.0 / math.sqrt(w * w + u[0] * u[0] + u[1] * u[1])
    return (w * inv, -u[1] * inv, u[0] * inv, 0.0)
