"""The rod plane (docs/model.md §5) and the impactor (docs/model.md §6): a sphere, or the
flat face of a drop weight; per-particle forces."""
import math

from numba import njit


@njit(cache=True)
def rod_force(y, y0, r, k, bonded, contact, d):
    """y force of the rod (plane y = d, normal +y) on one particle and its elastic energy.

    Rod-bonded particles: a glue spring k on the normal displacement since t=0 relative
    to the rod's own (tension and compression); the others: a repulsive contact
    k*(r - (y - d)) when closer than r. The rod force (compression positive) is the sum
    of these y forces.
    """
    if bonded:
        dy = y - y0 - d
        return -k * dy, 0.5 * k * dy * dy
    if contact and y - d < r:
        pen = r - (y - d)
        return k * pen, 0.5 * k * pen * pen
    return 0.0, 0.0


@njit(cache=True)
def plane_friction(vx, vz, wx, wz, r, fn, kn, ks_ratio, T0, T2, mu_s, mu_d, dt):
    """Tangential force of the rod plane (normal +y, at rest) on a particle touching it with
    normal force fn (> 0), the spheres' contact law (contacts.frictional_contact): a
    tangential spring ks = ks_ratio*kn grown by the slip of the contact point (x - r y^;
    its velocity v + w x (-r y^)) and scaled to mu_d*fn when it exceeds mu_s*fn.
    Returns (Fx, Fz, Mx, Mz, T0, T2, elastic energy of the spring); T is the spring's
    force on the particle."""
    ks = ks_ratio * kn
    T0 = T0 - ks * (vx + r * wz) * dt
    T2 = T2 - ks * (vz - r * wx) * dt
    t = math.sqrt(T0 * T0 + T2 * T2)
    if t > mu_s * fn:
        s = mu_d * fn / t
        T0 *= s
        T2 *= s
        t = mu_d * fn
    # moment of F at the contact point: (-r y^) x (T0, 0, T2)
    return T0, T2, -r * T2, r * T0, T0, T2, 0.5 * t * t / ks if ks > 0.0 else 0.0


@njit(cache=True)
def platen_glue_force(y, y0, k, d):
    """Normal-only glue spring of a particle to a platen displaced by d since t=0."""
    dy = y - y0 - d
    return -k * dy, 0.5 * k * dy * dy


# squared-distance margin of ball_contact_force's quick test: beyond it sqrt(dd) exceeds
# radius + r by ~5e-11 relative, far above the round-off of the exact test
BALL_CLEAR = 1.0 + 1e-10


@njit(cache=True)
def ball_contact_force(x, r, c, radius, k):
    """Force of the ball (centre c, radius Rs) on a particle: k*(r - dist) along the
    outward normal when dist = |x - c| - Rs < r; returns (F, energy)."""
    d0 = x[0] - c[0]
    d1 = x[1] - c[1]
    d2 = x[2] - c[2]
    dd = d0 * d0 + d1 * d1 + d2 * d2
    reach = radius + r
    if dd > BALL_CLEAR * reach * reach:
        # clear of the ball by far more than round-off: no root (most particles)
        return (0.0, 0.0, 0.0), 0.0
    dc = math.sqrt(dd)
    pen = r - (dc - radius)
    if pen <= 0.0 or dc == 0.0:
        return (0.0, 0.0, 0.0), 0.0
    s = k * pen / dc
    return (s * d0, s * d1, s * d2), 0.5 * k * pen * pen


@njit(cache=True)
def flat_face_force(x, r, c, radius, k):
    """Force of a flat-faced weight (its face the disc of `radius` at height c[1], centred
    on (c[0], c[2]), normal -y) on a particle whose centre lies under the disc:
    k*(y + r - c[1]) downwards when that is positive; returns (F, energy)."""
    d0 = x[0] - c[0]
    d2 = x[2] - c[2]
    pen = x[1] + r - c[1]
    if pen <= 0.0 or d0 * d0 + d2 * d2 > radius * radius:
        return (0.0, 0.0, 0.0), 0.0
    return (0.0, -k * pen, 0.0), 0.5 * k * pen * pen
