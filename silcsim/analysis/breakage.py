"""Comminution breakage parameters from virtual impacts (docs/breakage.md).

- the t-family: t_n = % of the mass passing 1/n of the initial size (JK drop-weight test;
  Narayanan & Whiten 1988), with a flag where the sieve is finer than the spheres;
- the specific energy in kWh/t;
- the JK breakage model t10 = A (1 - exp(-b Ecs)) and its fit;
- Tavares's breakage probability: a log-normal distribution of specific fracture energy
  (median E50, spread sigma) per size, and E50(d) = Einf (1 + (d0 / d)^phi);
- Tavares & King's damage accumulation over repeated impacts;
- Vogel & Peukert's breakage probability S = 1 - exp(-fMat x k (W - Wmin)) and its fit;
- liberation: each fragment's weak-phase content and the liberation spectrum.

Units: mm, g, mJ; specific energies in J/kg (= mJ/g) or kWh/t as the names say.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.optimize import brentq, curve_fit, minimize_scalar

from .signals import fit_lognormal, lognormal_cdf

__all__ = [
    "T_FAMILY", "J_PER_KG_PER_KWH_PER_T", "t_values", "t_family", "kwh_per_t",
    "jk_t10", "fit_jk", "lognormal_fit", "breakage_probability", "e50_size",
    "fit_e50_size", "tk_damage_increment", "tk_damage_sequence", "fit_tk_gamma",
    "stiffness_damage", "fragment_phase_content", "liberation_spectrum",
    "LIBERATION_CLASSES", "impacts_to_break", "energy_for_t10", "fit_tavares_king",
    "vogel_peukert_probability", "fit_vogel_peukert",
]

#: the t-values reported per run: t2, t4, t10, t25, t50, t75
T_FAMILY = (2, 4, 10, 25, 50, 75)
#: 1 kWh/t = 3.6e6 J / 1000 kg
J_PER_KG_PER_KWH_PER_T = 3600.0


def kwh_per_t(energy_mJ, mass_g):
    """Specific energy in kWh/t of `energy_mJ` given to `mass_g` (mJ/g = J/kg; /3600)."""
    return np.asarray(energy_mJ, dtype=float) / np.asarray(mass_g, dtype=float) \
        / J_PER_KG_PER_KWH_PER_T


def t_values(diameters_mm, masses_g, initial_size_mm: float, ns=T_FAMILY) -> dict:
    """t_n for each n in `ns`: the mass percentage of fragments passing (strictly smaller
    than, as analysis.sieve_distribution) the aperture initial_size_mm / n."""
    d = np.asarray(diameters_mm, dtype=float).ravel()
    m = np.asarray(masses_g, dtype=float).ravel()
    if d.size != m.size:
        raise ValueError("diameters and masses differ in length")
    total = float(m.sum())
    out = {}
    for n in ns:
        s = float(initial_size_mm) / n
        out[n] = 100.0 * float(m[d < s].sum()) / total if total > 0 else math.nan
    return out


def t_family(fragments_df: pd.DataFrame, initial_size_mm: float, sphere_diameter_max_mm:
             float, ns=T_FAMILY) -> dict:
    """The summary columns of the t-family of one run: `t{n}_pct`, the sieve
    `t{n}_sieve_mm`, and `t{n}_resolved` (False when the sieve is below the largest
    sphere diameter: a fragment is at least one sphere, so finer sizes are not resolved
    and t_n is a lower bound set by the packing, not the rock)."""
    tv = t_values(fragments_df["equivalent_diameter_mm"], fragments_df["mass_g"],
                  initial_size_mm, ns)
    out = {"initial_size_mm": float(initial_size_mm)}
    for n in ns:
        s = float(initial_size_mm) / n
        out[f"t{n}_pct"] = tv[n]
        out[f"t{n}_sieve_mm"] = s
        out[f"t{n}_resolved"] = bool(s >= sphere_diameter_max_mm)
    return out


# ------------------------------------------------------------------------ JK model
def jk_t10(ecs_kwh_per_t, A, b):
    """The JK breakage model: t10 = A (1 - exp(-b Ecs)), Ecs in kWh/t, t10 and A in %."""
    return A * (1.0 - np.exp(-b * np.asarray(ecs_kwh_per_t, dtype=float)))


def _se(pcov, k):
    v = float(pcov[k, k]) if np.all(np.isfinite(pcov)) else math.nan
    return math.sqrt(v) if v >= 0 else math.nan


def fit_jk(ecs_kwh_per_t, t10_pct) -> dict:
    """Least-squares fit of t10 = A (1 - exp(-b Ecs)); returns A, b, A*b with their
    standard errors (A*b's by the delta method), n and the rms residual. Fewer than 3
    finite points, or no rise of t10 with energy, give NaN parameters."""
    x = np.asarray(ecs_kwh_per_t, dtype=float).ravel()
    y = np.asarray(t10_pct, dtype=float).ravel()
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0)
    x, y = x[ok], y[ok]
    nan = dict(A=math.nan, A_se=math.nan, b=math.nan, b_se=math.nan, Ab=math.nan,
               Ab_se=math.nan, n=int(len(x)), rms_residual_pct=math.nan)
    if len(x) < 3 or np.ptp(x) <= 0 or y.max() <= 0:
        return nan
    A0 = min(100.0, 1.2 * y.max())
    b0 = 1.0 / float(np.median(x))
    try:
        p, pcov = curve_fit(jk_t10, x, y, p0=(A0, b0), bounds=([0.0, 0.0], [100.0, np.inf]),
                            maxfev=20000)
    except (RuntimeError, ValueError):
        return nan
    A, b = (float(v) for v in p)
    A_se, b_se = _se(pcov, 0), _se(pcov, 1)
    cov = float(pcov[0, 1]) if np.all(np.isfinite(pcov)) else math.nan
    var_ab = b * b * A_se**2 + A * A * b_se**2 + 2.0 * A * b * cov
    return dict(A=A, A_se=A_se, b=b, b_se=b_se, Ab=A * b,
                Ab_se=math.sqrt(var_ab) if var_ab >= 0 else math.nan, n=int(len(x)),
                rms_residual_pct=float(np.sqrt(np.mean((jk_t10(x, A, b) - y) ** 2))))


# ------------------------------------------------------------------- Tavares model
def lognormal_fit(energies) -> dict:
    """The log-normal fit of positive specific fracture energies (analysis.fit_lognormal:
    maximum likelihood, median E50 and spread sigma, with its goodness of fit) and the
    standard errors of the two parameters: se(E50) = E50 sigma / sqrt(n) (delta method
    on ln E50), se(sigma) = sigma / sqrt(2 n)."""
    f = fit_lognormal(energies)
    n, E50, s = f["n"], f["E50"], f["sigma"]
    f["E50_se"] = E50 * s / math.sqrt(n) if n >= 2 else math.nan
    f["sigma_se"] = s / math.sqrt(2.0 * n) if n >= 2 else math.nan
    return f


def breakage_probability(E, E50, sigma):
    """Tavares's breakage probability at specific energy E: the log-normal distribution
    function of the specimens' fracture energies (Eq. 4.5, analysis.lognormal_cdf)."""
    return lognormal_cdf(E, E50, sigma)


def e50_size(d_mm, Einf, d0_mm, phi):
    """Tavares's size dependence of the median specific fracture energy:
    E50(d) = Einf (1 + (d0 / d)^phi)."""
    return Einf * (1.0 + (d0_mm / np.asarray(d_mm, dtype=float)) ** phi)


def fit_e50_size(d_mm, e50, e50_se=None) -> dict:
    """Weighted least-squares fit of E50(d) = Einf (1 + (d0/d)^phi) over sizes; returns
    Einf, d0, phi with standard errors (NaN with fewer than 4 sizes: 3 parameters)."""
    d = np.asarray(d_mm, dtype=float).ravel()
    y = np.asarray(e50, dtype=float).ravel()
    w = None if e50_se is None else np.asarray(e50_se, dtype=float).ravel()
    ok = np.isfinite(d) & np.isfinite(y) & (d > 0) & (y > 0)
    if w is not None:
        ok &= np.isfinite(w) & (w > 0)
    d, y = d[ok], y[ok]
    w = w[ok] if w is not None else None
    nan = dict(Einf=math.nan, Einf_se=math.nan, d0_mm=math.nan, d0_mm_se=math.nan,
               phi=math.nan, phi_se=math.nan, n=int(len(d)))
    if len(np.unique(d)) < 4:
        return nan
    order = np.argsort(d)
    Einf0 = float(y[order][-1]) * 0.8
    p0 = (Einf0, float(np.median(d)), 1.0)
    try:
        p, pcov = curve_fit(e50_size, d, y, p0=p0, sigma=w, absolute_sigma=w is not None,
                            bounds=([0.0, 0.0, 0.01], [np.inf, np.inf, 10.0]), maxfev=50000)
    except (RuntimeError, ValueError):
        return nan
    return dict(Einf=float(p[0]), Einf_se=_se(pcov, 0), d0_mm=float(p[1]),
                d0_mm_se=_se(pcov, 1), phi=float(p[2]), phi_se=_se(pcov, 2), n=int(len(d)))


# --------------------------------------------------- Tavares & King damage model
def tk_damage_increment(Ek, Em_prev, gamma):
    """Tavares & King's (2002) damage of one impact of specific energy Ek on a particle
    whose fracture energy is Em_prev (Ek < Em_prev): the root D in (0, 1) of the implicit
    D = [2 gamma / (2 gamma - 5 D + 5) * Ek / Em_prev]^(2 gamma / 5)."""
    r = float(Ek) / float(Em_prev)
    if not 0.0 <= r < 1.0:
        raise ValueError("tk_damage_increment: needs 0 <= Ek < Em_prev (else it breaks)")
    if r == 0.0:
        return 0.0
    e = 2.0 * gamma / 5.0

    def f(D):
        return D - (2.0 * gamma / (2.0 * gamma - 5.0 * D + 5.0) * r) ** e
    return float(brentq(f, 0.0, 1.0, xtol=1e-15, rtol=1e-14))


def _tk_rows(Ek, Em0, gamma, n_impacts: int) -> list:
    rows, Em = [], float(Em0)
    for n in range(1, int(n_impacts) + 1):
        broke = Ek >= Em
        D = 1.0 if broke else tk_damage_increment(Ek, Em, gamma)
        Em_new = 0.0 if broke else Em * (1.0 - D)
        rows.append((n, D, Em_new, broke))
        if broke:
            break
        Em = Em_new
    return rows


def tk_damage_sequence(Ek, Em0, gamma, n_impacts: int) -> pd.DataFrame:
    """The model's impacts: per impact n, the damage D_n, the fracture energy left
    Em_n = Em_{n-1} (1 - D_n), and whether the particle breaks (Ek >= Em_{n-1})."""
    return pd.DataFrame(_tk_rows(Ek, Em0, gamma, n_impacts),
                        columns=["impact", "damage", "fracture_energy_left", "broken"])


def _tk_damages(Ek, Em0, gamma, n: int) -> np.ndarray:
    """The model's damages of n impacts (1 from the one that breaks it on), for the fits."""
    d = np.array([row[1] for row in _tk_rows(Ek, Em0, gamma, n)])
    return np.pad(d, (0, n - len(d)), constant_values=1.0)


def stiffness_damage(stiffness) -> np.ndarray:
    """The damage each impact did, from the specimen's stiffness measured during each
    impact (continuum damage: k_{n+1} = k_n (1 - D_n), the stiffness of impact n+1 being
    the specimen's after impact n): D_n = 1 - k_{n+1} / k_n; NaN for the last impact,
    whose damage no later impact measures."""
    k = np.asarray(stiffness, dtype=float).ravel()
    D = np.full(len(k), np.nan)
    if len(k) > 1:
        D[:-1] = 1.0 - k[1:] / k[:-1]
    return D


def fit_tk_gamma(Ek, Em0, damage) -> dict:
    """The damage-accumulation coefficient gamma of Tavares & King from the measured
    damage D_1..D_m of impacts at specific energy Ek on particles of initial fracture
    energy Em0 (the impacts before breakage): least squares of the model's D_n, solved
    on gamma in (0.05, 30). Returns gamma, its standard error (from the
    residuals and the numerical derivative), n and the rms residual."""
    Dm = np.asarray(damage, dtype=float).ravel()
    Dm = Dm[np.isfinite(Dm)]
    nan = dict(gamma=math.nan, gamma_se=math.nan, n=int(len(Dm)), rms_residual=math.nan)
    if len(Dm) == 0 or not (Ek > 0 and Em0 > 0) or Ek >= Em0:
        return nan

    def model(g):
        return _tk_damages(Ek, Em0, g, len(Dm))

    def sse(g):
        return float(np.sum((model(g) - Dm) ** 2))

    grid = np.geomspace(0.05, 30.0, 200)
    vals = np.array([sse(g) for g in grid])
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    # refine on the bracket of the best grid point
    res = minimize_scalar(sse, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-10})
    g = float(res.x)
    r = model(g) - Dm
    h = 1e-6 * max(g, 1e-3)
    J = (model(g + h) - model(g - h)) / (2.0 * h)
    dof = max(len(Dm) - 1, 1)
    s2 = float(np.sum(r**2)) / dof
    jj = float(J @ J)
    se = math.sqrt(s2 / jj) if jj > 0 and len(Dm) > 1 else math.nan
    return dict(gamma=g, gamma_se=se, n=int(len(Dm)),
                rms_residual=float(np.sqrt(np.mean(r**2))))


def fit_tavares_king(Ek, damage, Em0=None) -> dict:
    """Tavares & King's damage-accumulation coefficient gamma (and, when `Em0` is not
    given, the initial specific fracture energy Em0 > Ek) from the measured damage of
    successive impacts at specific energy Ek that did not break the particle: least
    squares of the model's damages, with standard errors from the Jacobian. With Em0
    given this is fit_tk_gamma."""
    from scipy.optimize import least_squares

    if Em0 is not None:
        f = fit_tk_gamma(Ek, Em0, damage)
        f.update(Em0=float(Em0), Em0_se=0.0)
        return f
    Dm = np.asarray(damage, dtype=float).ravel()
    Dm = Dm[np.isfinite(Dm)]
    nan = dict(gamma=math.nan, gamma_se=math.nan, Em0=math.nan, Em0_se=math.nan,
               n=int(len(Dm)), rms_residual=math.nan, note="")
    if len(Dm) < 2 or not Ek > 0:
        nan["note"] = "needs the damage of at least 2 impacts that did not break it"
        return nan

    def model(p):          # p = (ln(Em0 / Ek - 1), ln gamma), kept in a sane box
        p = np.clip(p, [-12.0, -5.0], [12.0, 4.0])
        return _tk_damages(Ek, Ek * (1.0 + math.exp(p[0])), math.exp(p[1]), len(Dm))

    best = None
    for u in np.linspace(-3.0, 4.0, 15):          # Em0 / Ek from 1.05 to 56
        for v in np.log([0.3, 1.0, 3.0, 10.0]):
            r = float(np.sum((model((u, v)) - Dm) ** 2))
            if best is None or r < best[0]:
                best = (r, u, v)
    res = least_squares(lambda p: model(p) - Dm, x0=best[1:],
                        bounds=([-12.0, -5.0], [12.0, 4.0]))
    u, v = res.x
    em0, g = Ek * (1.0 + math.exp(u)), math.exp(v)
    r = res.fun
    dof = len(Dm) - 2
    J = res.jac
    out = dict(gamma=g, Em0=em0, n=int(len(Dm)), rms_residual=float(np.sqrt(np.mean(r**2))),
               gamma_se=math.nan, Em0_se=math.nan, note="")
    if abs(u) > 11.0 or v <= -4.9 or v >= 3.9:
        # at the edge of the search box: the damages do not determine the parameters
        # (e.g. no damage after the first impacts: no accumulation to fit)
        nan["note"] = "not identifiable: the fit ran to the edge of its search range"
        return nan
    if dof > 0:
        try:
            cov = np.linalg.inv(J.T @ J) * float(r @ r) / dof
        except np.linalg.LinAlgError:
            return out
        # back to (Em0, gamma) by the delta method
        du = Ek * math.exp(u)
        out["Em0_se"] = float(abs(du) * math.sqrt(max(cov[0, 0], 0.0)))
        out["gamma_se"] = float(g * math.sqrt(max(cov[1, 1], 0.0)))
    return out


def impacts_to_break(Ek, Em0, gamma, max_impacts: int = 10000) -> int:
    """The number of impacts at Ek that break a particle of fracture energy Em0 in the
    Tavares-King model (0 when it never breaks within max_impacts)."""
    seq = tk_damage_sequence(Ek, Em0, gamma, max_impacts)
    return int(seq["impact"].iloc[-1]) if bool(seq["broken"].iloc[-1]) else 0


# ---------------------------------------------------------------------- liberation
#: classes of weak-phase volume content (%) of the liberation spectrum: 0 (the strong
#: phase liberated), (0, 10], (10, 20], ..., (90, 100), 100 (the weak phase liberated)
LIBERATION_CLASSES = ("0", "0-10", "10-20", "20-30", "30-40", "40-50", "50-60", "60-70",
                      "70-80", "80-90", "90-100", "100")


def fragment_phase_content(labels, phase_weak, radii, density) -> pd.DataFrame:
    """Per fragment: its mass and the volume fraction of the weak phase in it
    (`weak_fraction`, 0..1), from the particle labels of analysis.fragments and a
    per-particle flag of the weak phase."""
    lab = np.asarray(labels, dtype=np.int64).ravel()
    weak = np.asarray(phase_weak, dtype=bool).ravel()
    r = np.asarray(radii, dtype=float).ravel()
    if not (len(lab) == len(weak) == len(r)):
        raise ValueError("labels, phase flags and radii differ in length")
    k = int(lab.max()) + 1 if len(lab) else 0
    vol = 4.0 / 3.0 * np.pi * r**3
    v = np.bincount(lab, weights=vol, minlength=k)
    vw = np.bincount(lab, weights=vol * weak, minlength=k)
    rho = np.broadcast_to(np.asarray(density, dtype=float), r.shape)
    m = np.bincount(lab, weights=vol * rho, minlength=k)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = np.where(v > 0, vw / v, np.nan)
    return pd.DataFrame({"fragment_id": np.arange(k), "mass_g": m, "volume_mm3": v,
                         "weak_fraction": frac})


def _liberation_class(frac: np.ndarray) -> np.ndarray:
    pct = 100.0 * np.asarray(frac, dtype=float)
    out = np.empty(len(pct), dtype=object)
    out[pct <= 0.0] = "0"
    out[pct >= 100.0] = "100"
    mid = (pct > 0.0) & (pct < 100.0)
    k = np.clip(np.ceil(pct[mid] / 10.0).astype(int), 1, 10)
    out[mid] = [LIBERATION_CLASSES[i] for i in k]
    return out


def liberation_spectrum(phase_content: pd.DataFrame) -> pd.DataFrame:
    """The liberation spectrum: the mass percentage of the fragments in each class of
    weak-phase content (LIBERATION_CLASSES), and the weak-phase mass in each class as a
    percentage of all the weak phase (how much of it is exposed in liberated pieces)."""
    pc = phase_content
    cls = _liberation_class(pc["weak_fraction"].to_numpy())
    m = pc["mass_g"].to_numpy()
    mw = m * np.nan_to_num(pc["weak_fraction"].to_numpy())
    total, total_w = float(m.sum()), float(mw.sum())
    rows = []
    for c in LIBERATION_CLASSES:
        sel = cls == c
        rows.append((c, 100.0 * m[sel].sum() / total if total > 0 else math.nan,
                     100.0 * mw[sel].sum() / total_w if total_w > 0 else math.nan,
                     int(sel.sum())))
    return pd.DataFrame(rows, columns=["weak_content_class_pct", "mass_pct",
                                       "weak_phase_mass_pct", "n_fragments"])


def energy_for_t10(t10_pct, A, b):
    """The specific energy (kWh/t) at which the JK model gives `t10_pct` (NaN beyond A)."""
    if not (0 <= t10_pct < A and b > 0):
        return math.nan
    return -math.log(1.0 - t10_pct / A) / b


# ------------------------------------------------------------ Vogel & Peukert model
def vogel_peukert_probability(W_J_per_kg, size_mm, f_mat, W_min_J_per_kg, impacts=1):
    """Vogel & Peukert's breakage probability S = 1 - exp(-f_mat x k (W - W_min)) (0 below
    W_min): W the specific kinetic energy of an impact (J/kg), x the particle size (here
    in mm, converted to m: f_mat in kg J^-1 m^-1 as they report it), k the impacts."""
    W = np.asarray(W_J_per_kg, dtype=float)
    x_m = np.asarray(size_mm, dtype=float) * 1e-3
    z = f_mat * x_m * impacts * np.maximum(W - W_min_J_per_kg, 0.0)
    return -np.expm1(-z)


def fit_vogel_peukert(W_J_per_kg, broken, size_mm, impacts=1) -> dict:
    """Maximum-likelihood fit of f_mat and W_min (vogel_peukert_probability) to impacts
    at one size: one row per specimen, `broken` whether its impact(s) at W broke it.
    Standard errors from the observed information (the inverse Hessian of the negative
    log-likelihood). Needs a broken and an unbroken specimen, else NaN parameters; W_min
    is bounded by the lowest energy that broke one."""
    W = np.asarray(W_J_per_kg, dtype=float).ravel()
    y = np.asarray(broken, dtype=bool).ravel()
    if W.size != y.size:
        raise ValueError("energies and outcomes differ in length")
    ok = np.isfinite(W)
    W, y = W[ok], y[ok]
    x_m = float(size_mm) * 1e-3 * impacts
    nan = dict(f_mat=math.nan, f_mat_se=math.nan, W_min=math.nan, W_min_se=math.nan,
               n=int(W.size), n_broken=int(y.sum()), size_mm=float(size_mm))
    if not (y.any() and (~y).any()):
        return nan
    w_hi = float(W[y].min())                  # S(W) = 0 at and below W_min

    def nll(p):
        lf, wmin = p
        z = math.exp(lf) * x_m * np.maximum(W - wmin, 0.0)
        # broken: log(1 - e^-z); unbroken: -z
        with np.errstate(divide="ignore"):
            lb = np.log(-np.expm1(-z[y]))
        if not np.all(np.isfinite(lb)):
            return 1e300
        return float(z[~y].sum() - lb.sum())

    from scipy.optimize import minimize
    best = None
    spread = max(float(np.ptp(W)), 1e-12)
    for frac in (0.0, 0.5, 0.9):
        w0 = float(W.min()) - spread * 0.1 if frac == 0.0 else frac * w_hi
        w0 = min(w0, w_hi * (1 - 1e-9))
        f0 = 1.0 / (x_m * max(float(np.median(W)) - w0, 1e-12))
        r = minimize(nll, (math.log(f0), w0), method="Nelder-Mead",
                     options=dict(xatol=1e-10, fatol=1e-12, maxiter=20000))
        if best is None or r.fun < best.fun:
            best = r
    lf, wmin = float(best.x[0]), min(float(best.x[1]), w_hi)
    f_mat = math.exp(lf)
    # observed information in (f_mat, W_min) by central differences
    p = np.array([f_mat, wmin])
    h = np.array([f_mat * 1e-4, max(abs(wmin), spread) * 1e-5])

    def nll_direct(q):
        return nll((math.log(max(q[0], 1e-300)), q[1]))

    H = np.empty((2, 2))
    for a in range(2):
        for b in range(2):
            ea = np.eye(2)[a] * h[a]
            eb = np.eye(2)[b] * h[b]
            H[a, b] = (nll_direct(p + ea + eb) - nll_direct(p + ea - eb)
                       - nll_direct(p - ea + eb) + nll_direct(p - ea - eb)) / (4 * h[a] * h[b])
    try:
        cov = np.linalg.inv(H)
        se = np.sqrt(np.where(np.diag(cov) > 0, np.diag(cov), np.nan))
    except np.linalg.LinAlgError:
        se = np.array([math.nan, math.nan])
    return dict(f_mat=f_mat, f_mat_se=float(se[0]), W_min=wmin, W_min_se=float(se[1]),
                n=int(W.size), n_broken=int(y.sum()), size_mm=float(size_mm))
