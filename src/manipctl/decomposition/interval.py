"""Proven enclosures of model B over an operating region: interval arithmetic and branch and bound.

:func:`enclose` returns an :class:`~manipctl.decomposition.enclosure.Enclosure` with
``method="interval"`` and ``rigorous=True``: on every sub-box of a partition of the region box
``(q, qd, qdd, payload)`` each interval provably contains the entry of ``A(x)``, ``B(x)``, ``c(x)`` and
``H(q)^-1`` of model B (additive gravity form, the layout of :mod:`manipctl.decomposition.enclosure`) at
every point of the sub-box, for the exact real-number model whose data are the robot file's floats.

How the enclosures are computed
-------------------------------
1. **Closed forms.** The composite-rigid-body mass matrix ``M`` and the Newton-Euler bias
   ``C(q, qd) qd + G(q)`` of :func:`manipctl.dynamics.codegen._symbolic_dynamics` are expanded by sympy
   into polynomials in ``c_i = cos(q_i + offset_i)``, ``s_i = sin(q_i + offset_i)`` and ``qd`` whose
   coefficients are linear in the inertial parameters and polynomial in the D-H geometry. Every other
   quantity is derived exactly on these polynomials: the Coriolis factor ``D`` (the coefficients of
   ``qd_k qd_m``), ``G`` (the ``qd``-free part), ``G_q``, ``Mdot = sum_k qd_k dM/dq_k`` and
   ``Ddot = sum_k qd_k dD/dq_k`` (``d/dq_k = -s_k d/dc_k + c_k d/ds_k``).
2. **Payload.** The parameters are affine in the payload mass, ``pi(m) = pi(0) + m (pi(1) - pi(0))``,
   so each polynomial is stored as ``P0 + m P1`` (both coefficient sets as arb balls, the difference
   formed in ball arithmetic), and the payload interval enters every entry once.
3. **Ball arithmetic.** On a sub-box, each polynomial is evaluated in python-flint ``arb`` arithmetic
   (outward rounding; constants are the exact values of the robot file's floats, ``cos alpha`` and
   ``sin alpha`` are arb enclosures); the entries of a matrix of polynomials (:class:`PolyMatrix`) are
   evaluated together as the product of their coefficient matrices with the ball vector of their monomials.
   ``cos`` and ``sin`` of an angle interval are their exact ranges (end values and the extrema at multiples
   of pi/2 inside the interval). ``H = M + diag(J_r)`` is
   inverted by ``arb_mat.inv`` (a rigorous enclosure of the inverse of every matrix in the interval
   matrix), then::

       Psi_2 = -r I - H^-1 ((R_L - r I) H + diag(B_r) + Mdot + D V(qd))
       Psi_1 = -H^-1 (diag(R_L B_r + K_E) + R_L D V(qd) + Ddot V(qd) + D V(qdd) + G_q)
       B_theta = H^-1 K_u,      gamma = -H^-1 R_L G

   which is model B's ``Psi_2 = -H^-1 (B_r + R_L J_r + R_L M + C~)`` rewritten with ``R_L (J_r + M) = R_L H``
   (``r`` is the first entry of ``R_L``; for equal ``R_L`` the large term ``R_L`` is then exact instead of
   being smeared by the width of ``H^-1``).
4. **Branch and bound.** The region box is bisected until every sub-box's interval of every entry
   overshoots the range sampled over the whole region (the float kernel at random points, corners and
   the sub-box midpoints) by at most ``rel_tol`` times that range (or an absolute floor, ``floor_rel``
   times the entry's magnitude, for entries that hardly vary), or ``max_boxes`` is reached. The
   bisected dimension is the one whose halves have the smallest normalised widths of the offending
   entries (every candidate split is evaluated; angles on which ``M`` and ``G`` do not depend are never
   split). The hull of the sub-boxes then exceeds the sampled range by at most ``rel_tol`` of the range
   on each side.

:func:`decompose_interval` turns an enclosure into a :class:`~manipctl.decomposition.bounds.Decomposition`
whose every interval is the hull over the sub-boxes of a rigorous per-box interval.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from manipctl.decomposition.enclosure import BoxEnclosure, Enclosure, _model_b_points, split_box
from manipctl.decomposition.region import OperatingRegion
from manipctl.errors import ConfigError, DesignError

__all__ = ["enclose", "decompose_interval", "IntervalKernel", "PolyMatrix", "interval_kernel"]


def _flint():
    try:
        import flint
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise ConfigError("interval enclosures need python-flint (pip install python-flint)") from exc
    return flint


# -------------------------------------------------------------------------------------------------
# polynomials in (c_0..c_{N-1}, s_0.., qd_0.., qdd_0..) with coefficients (P0, P1): value P0 + m P1
# -------------------------------------------------------------------------------------------------
def _padd(p: dict, q: dict, scale=None) -> dict:
    """``p + scale * q`` (scale an arb, or None for 1)."""
    out = dict(p)
    for e, (a, b) in q.items():
        if scale is not None:
            a, b = a * scale, b * scale
        if e in out:
            a0, b0 = out[e]
            out[e] = (a0 + a, b0 + b)
        else:
            out[e] = (a, b)
    return out


def _pscale(p: dict, scale) -> dict:
    return {e: (a * scale, b * scale) for e, (a, b) in p.items()}


def _pshift(p: dict, idx: int) -> dict:
    """``p * x_idx`` (x the generator of index idx)."""
    out = {}
    for e, ab in p.items():
        e2 = list(e)
        e2[idx] += 1
        out[tuple(e2)] = ab
    return out


def _pdq(p: dict, k: int, n: int) -> dict:
    """``dp/dq_k`` with ``dc_k/dq_k = -s_k`` and ``ds_k/dq_k = c_k``."""
    out: dict = {}
    ci, si = k, n + k
    for e, (a, b) in p.items():
        if e[ci]:
            e2 = list(e)
            f = -e[ci]
            e2[ci] -= 1
            e2[si] += 1
            out = _padd(out, {tuple(e2): (a * f, b * f)})
        if e[si]:
            e2 = list(e)
            f = e[si]
            e2[si] -= 1
            e2[ci] += 1
            out = _padd(out, {tuple(e2): (a * f, b * f)})
    return out


def _reduce_trig(p: dict, n: int) -> dict:
    """Apply ``s_k^2 = 1 - c_k^2`` until no ``s_k`` has a power above 1 (exact; it removes the
    ``c_k^2 + s_k^2`` pairs whose interval evaluation would not cancel)."""
    out: dict = {}
    stack = list(p.items())
    while stack:
        e, (a, b) = stack.pop()
        k = next((i for i in range(n) if e[n + i] >= 2), None)
        if k is None:
            out = _padd(out, {e: (a, b)})
            continue
        e1 = list(e)
        e1[n + k] -= 2
        stack.append((tuple(e1), (a, b)))
        e2 = list(e1)
        e2[k] += 2
        stack.append((tuple(e2), (-a, -b)))
    return out


def _select_qd(p: dict, n: int, qd_exps: tuple[int, ...]) -> dict:
    """The part of p with the given ``qd`` exponents, those exponents set to 0."""
    out = {}
    for e, ab in p.items():
        if tuple(e[2 * n:3 * n]) == qd_exps:
            e2 = list(e)
            e2[2 * n:3 * n] = [0] * n
            out[tuple(e2)] = ab
    return out


def _sympy_number_to_arb(arb, x):
    import sympy as sp

    x = sp.nsimplify(x) if not isinstance(x, (sp.Integer, sp.Rational)) else x
    if isinstance(x, sp.Integer):
        return arb(int(x))
    if isinstance(x, sp.Rational):
        return arb(int(x.p)) / arb(int(x.q))
    raise RuntimeError(f"interval: unexpected non-rational constant {x!r} in the closed forms")


@lru_cache(maxsize=16)
def _symbolic_polys(dh_bytes: bytes, grav_bytes: bytes, n: int):
    """Expanded M (i <= j) and bias polynomials of one geometry: sympy terms, cached per geometry.

    Returns ``(M_terms, bias_terms, geo_values)``: each ``*_terms`` entry maps a monomial exponent tuple
    over ``(c, s, qd)`` to a list of ``(rational, pi_index, {geo symbol name: power})``, and ``geo_values``
    maps geometry symbol names to ``('cos'|'sin'|'val', float)``.
    """
    import sympy as sp

    from manipctl.dynamics.codegen import _symbolic_dynamics

    dh = np.frombuffer(dh_bytes, dtype=float).reshape(n, 4)
    grav = np.frombuffer(grav_bytes, dtype=float)
    c = sp.symbols(f"c0:{n}")
    s = sp.symbols(f"s0:{n}")
    qd = sp.symbols(f"qd0:{n}")
    pis = [sp.symbols(f"pi{i}_0:10") for i in range(n)]
    pi_index = {sym: 10 * i + k for i in range(n) for k, sym in enumerate(pis[i])}
    geo_values: dict[str, tuple[str, float]] = {}
    geo = []
    for i in range(n):
        a, alpha, d, _ = (float(v) for v in dh[i])
        row = []
        for nm, kind, val in (("a", "val", a), ("ca", "cos", alpha), ("sa", "sin", alpha), ("d", "val", d)):
            exact = {"val": val == 0.0, "cos": alpha == 0.0, "sin": alpha == 0.0}[kind]
            if exact:  # exactly 0 (a, d, sin 0) or exactly 1 (cos 0)
                row.append(sp.Integer(1) if kind == "cos" else sp.Integer(0))
            else:
                sym = sp.Symbol(f"{nm}{i}")
                geo_values[sym.name] = (kind, val)
                row.append(sym)
        geo.append(tuple(row))
    gsyms = []
    for k in range(3):
        if float(grav[k]) == 0.0:
            gsyms.append(sp.Integer(0))
        else:
            sym = sp.Symbol(f"g{k}")
            geo_values[sym.name] = ("val", float(grav[k]))
            gsyms.append(sym)
    M, bias = _symbolic_dynamics(sp, geo, c, s, qd, pis, gsyms)
    gens = list(c) + list(s) + list(qd)
    geo_syms = [sp.Symbol(k) for k in geo_values]

    def terms(expr):
        out: dict = {}
        if expr == 0:
            return out
        poly = sp.Poly(sp.expand(expr), *gens)
        for mon, coef in poly.terms():
            lst = []
            for term, val in sp.expand(coef).as_coefficients_dict().items():
                factors = term.as_powers_dict()
                pk = [f for f in factors if f in pi_index]
                if len(pk) != 1 or factors[pk[0]] != 1:
                    raise RuntimeError(f"interval: coefficient not linear in the inertial parameters: {term}")
                gp = {str(g): int(factors[g]) for g in geo_syms if g in factors}
                if len(gp) + 1 != len(factors):
                    raise RuntimeError(f"interval: unexpected factor in {term}")
                lst.append((sp.Rational(val), pi_index[pk[0]], gp))
            if lst:
                out[tuple(int(v) for v in mon)] = lst
        return out

    M_terms = {(i, j): terms(e) for (i, j), e in M.items()}
    bias_terms = [terms(e) for e in bias]
    return M_terms, bias_terms, geo_values


# -------------------------------------------------------------------------------------------------
def _arb_interval(arb, lo: float, hi: float):
    """The arb ball containing ``[lo, hi]`` (floats, exact)."""
    if lo == hi:
        return arb(lo)
    return arb(lo).union(arb(hi))


def _lo_hi(x) -> tuple[float, float]:
    """Float bounds of an arb ball, rounded outward (nan balls give -inf, inf)."""
    if not x.is_finite():
        return -np.inf, np.inf
    # math.nextafter: the same float as np.nextafter, without numpy's per-call overhead (a hot path)
    return math.nextafter(float(x.lower()), -math.inf), math.nextafter(float(x.upper()), math.inf)


def _trig_range(arb, lo: float, hi: float, offset: float):
    """(cos, sin) of ``theta = q + offset`` over ``q in [lo, hi]``: enclosures of the exact ranges."""
    tl = arb(lo) + arb(offset)
    th = arb(hi) + arb(offset)
    if lo == hi:
        return tl.cos(), tl.sin()
    half_pi = arb.pi() / 2
    cs, ss = [tl.cos(), th.cos()], [tl.sin(), th.sin()]
    # multiples k pi/2 that may lie in [tl, th]: k from floor(tl / (pi/2)) to ceil(th / (pi/2))
    k0 = int(np.floor(float((tl / half_pi).lower()))) - 1
    k1 = int(np.ceil(float((th / half_pi).upper()))) + 1
    for k in range(k0, k1 + 1):
        x = half_pi * k
        inside_possible = not (x < tl) and not (x > th)  # arb comparisons: True only when certain
        if not inside_possible:
            continue
        kk = k % 4  # cos, sin at k pi/2
        cs.append(arb((1, 0, -1, 0)[kk]))
        ss.append(arb((0, 1, 0, -1)[kk]))
    cval, sval = cs[0], ss[0]
    for v in cs[1:]:
        cval = cval.union(v)
    for v in ss[1:]:
        sval = sval.union(v)
    return cval, sval


def _pow_tight(x, k: int):
    """``x**k`` for an arb ball, from its end points (the exact range of the power)."""
    if k == 1:
        return x
    arb = _flint().arb
    lo, hi = x.lower(), x.upper()
    pl, ph = lo ** k, hi ** k
    out = pl.union(ph)
    if k % 2 == 0 and not (lo > 0) and not (hi < 0):  # 0 may lie inside
        out = out.union(arb(0))
    return out


def _intersect_mat(arb_mat, a, b):
    """Element-wise intersection of two enclosures of the same matrix (float end points, outward)."""
    arb = _flint().arb
    rows = []
    for i in range(a.nrows()):
        row = []
        for j in range(a.ncols()):
            l1, h1 = _lo_hi(a[i, j])
            l2, h2 = _lo_hi(b[i, j])
            lo, hi = max(l1, l2), min(h1, h2)
            row.append(_arb_interval(arb, lo, hi) if lo <= hi else b[i, j])
        rows.append(row)
    return arb_mat(rows)


class PolyMatrix:
    """A matrix of polynomials (rows of the dicts of :class:`IntervalKernel`), evaluated over a box as one
    product: the distinct monomials of all its entries form one ball vector ``v``, and ``S0 = C0 v``,
    ``S1 = C1 v`` with the coefficient matrices ``C0``, ``C1`` (arb, one row per entry), in flint's C code
    instead of a Python loop over the terms of every entry.

    The rows are the dicts themselves (indexing and iterating give them, as for a nested list). The
    coefficient matrices are built on the first evaluation and kept: entries changed after it are not seen
    (build a new PolyMatrix). Each entry's value is an enclosure like the term-by-term sum (flint rounds the
    dot product once instead of term by term; on puma3 the radii agree to 1e-7 relative).
    """

    __slots__ = ("rows", "_compiled")

    def __init__(self, rows):
        self.rows = [list(r) for r in rows]
        self._compiled = None

    def __getitem__(self, i):
        return self.rows[i]

    def __iter__(self):
        return iter(self.rows)

    def __len__(self):
        return len(self.rows)

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.rows), (len(self.rows[0]) if self.rows else 0)

    def compiled(self):
        """``(monomials, C0, C1)``: the exponent tuples in vector order and the arb coefficient matrices
        (None for both when every entry is zero)."""
        if self._compiled is None:
            fl = _flint()
            entries = [p for row in self.rows for p in row]
            monos = sorted({e for p in entries for e in p})
            if not monos:
                self._compiled = ((), None, None)
            else:
                col = {e: k for k, e in enumerate(monos)}
                zero = fl.arb(0)
                c0 = [[zero] * len(monos) for _ in entries]
                c1 = [[zero] * len(monos) for _ in entries]
                for r, p in enumerate(entries):
                    for e, (a, b) in p.items():
                        c0[r][col[e]] = a
                        c1[r][col[e]] = b
                self._compiled = (tuple(monos), fl.arb_mat(c0), fl.arb_mat(c1))
        return self._compiled


def _as_poly_matrix(polys) -> PolyMatrix:
    return polys if isinstance(polys, PolyMatrix) else PolyMatrix(polys)


@dataclass
class IntervalKernel:
    """The interval evaluator of model B for one model (built by :func:`interval_kernel`).

    Attributes
    ----------
    n : int
        Number of joints N.
    polys : dict
        Polynomials as dicts {exponents over ``(c, s, qd, qdd)`` (4N ints): (P0, P1) arb coefficients},
        value ``P0 + m P1``: ``Mcs`` (N x N, M), ``dMcs`` ({d: dM/dq_d}), ``X2p`` and ``X1`` ({velocity
        exponents (2N,): (N x N polynomials in (c, s), {d: their d/dq_d})}: the bracketed matrices of
        Psi_2 and Psi_1 in the module docstring split by monomials of qd, qdd), ``RLG`` (R_L G, N x 1,
        with its angle derivatives); each matrix a :class:`PolyMatrix`.
    motors : dict
        arb constants: ``J_r``, ``B_r``, ``R_L``, ``K_E``, ``K_u`` (lists of N), ``r`` (the scalar split
        off R_L).
    q_dependent : ndarray of bool, shape (N,)
        True where some polynomial depends on q_i.
    offsets : ndarray, shape (N,)
        D-H joint offsets, rad.
    """

    n: int
    polys: dict
    motors: dict
    q_dependent: np.ndarray
    offsets: np.ndarray

    @property
    def q_dims(self) -> list[int]:
        """Indices of the angles on which M and G depend."""
        return [int(d) for d in np.flatnonzero(self.q_dependent)]

    # -- evaluation --------------------------------------------------------------------------------
    def _gens(self, lo: np.ndarray, hi: np.ndarray):
        arb = _flint().arb
        n = self.n
        c, s = [], []
        for i in range(n):
            ci, si = _trig_range(arb, float(lo[i]), float(hi[i]), float(self.offsets[i]))
            c.append(ci)
            s.append(si)
        qd = [_arb_interval(arb, float(lo[n + i]), float(hi[n + i])) for i in range(n)]
        qdd = [_arb_interval(arb, float(lo[2 * n + i]), float(hi[2 * n + i])) for i in range(n)]
        m = _arb_interval(arb, float(lo[3 * n]), float(hi[3 * n]))
        return c + s + qd + qdd, m

    def eval_pair(self, p: dict, gens, cache: dict):
        """``(S0, S1)`` with ``p = S0 + m S1`` enclosed over the box of ``gens`` (arb balls)."""
        arb = _flint().arb
        s0 = arb(0)
        s1 = arb(0)
        for e, (a, b) in p.items():
            mono = self._monomial(e, gens, cache)
            s0 += a * mono
            s1 += b * mono
        return s0, s1

    def _monomial(self, e, gens, cache):
        """The ball of the monomial with exponents ``e`` over the box of ``gens`` (kept in ``cache``)."""
        mono = cache.get(e)
        if mono is None:
            mono = _flint().arb(1)
            for g, k in enumerate(e):
                if k:
                    key = (g, k)
                    pw = cache.get(key)
                    if pw is None:
                        pw = _pow_tight(gens[g], k)
                        cache[key] = pw
                    mono = mono * pw
            cache[e] = mono
        return mono

    def pair_mats(self, polys, gens, cache):
        """``(S0, S1)`` (arb_mat of the matrix's shape) with every entry ``p = S0 + m S1`` enclosed over the box
        of ``gens``: :class:`PolyMatrix` (or a nested list of polynomials)."""
        arb_mat = _flint().arb_mat
        pm = _as_poly_matrix(polys)
        rows, cols = pm.shape
        monos, C0, C1 = pm.compiled()
        if C0 is None:
            return arb_mat(rows, cols), arb_mat(rows, cols)
        v = arb_mat([[self._monomial(e, gens, cache)] for e in monos])
        S0, S1 = C0 * v, C1 * v
        return (arb_mat([[S0[i * cols + j, 0] for j in range(cols)] for i in range(rows)]),
                arb_mat([[S1[i * cols + j, 0] for j in range(cols)] for i in range(rows)]))

    def _mat(self, polys, gens, m, cache, part: str = "value"):
        """arb_mat of a matrix of polynomials (:class:`PolyMatrix` or nested list): ``value`` (S0 + m S1) or
        ``dm`` (S1)."""
        S0, S1 = self.pair_mats(polys, gens, cache)
        return S0 + S1 * m if part == "value" else S1

    def inertia(self, gens, m, cache: dict):
        """``H = M(q, m) + diag(J_r)`` enclosed over the box of ``gens`` and the payload ball ``m``."""
        fl = _flint()
        Jr = fl.arb_mat([[self.motors["J_r"][i] if i == j else fl.arb(0) for j in range(self.n)]
                         for i in range(self.n)])
        return self._mat(self.polys["Mcs"], gens, m, cache) + Jr

    def inertia_inverse(self, gens, m, cache: dict):
        """An enclosure of ``H^-1`` over the box (:meth:`inertia`), or None if ``H`` cannot be proven
        invertible there (the ball matrix's inversion meets a singular member)."""
        try:
            return self.inertia(gens, m, cache).inv()
        except ZeroDivisionError:
            return None

    def evaluate(self, lo: np.ndarray, hi: np.ndarray, mean_value: bool = True) -> dict | None:
        """Ball enclosures of the model-B quantities over the box ``[lo, hi]`` (3N + 1,).

        Each product ``F = H^-1 X`` (X one of the q-, payload-dependent coefficient matrices of a
        velocity monomial, see :func:`interval_kernel`) is enclosed in the mean-value form over the angle
        and payload intervals, ``F(z^) + sum_d H^-1 (dX/dz_d - dH/dz_d F) (z_d - z^_d)`` (the derivative
        factors enclosed over the box, z^ the box midpoint), intersected with the direct product of the
        box enclosures; the velocity monomials then multiply them exactly once each.

        Returns a dict of arb objects: ``Hinv``, ``Psi1``, ``Psi2``, ``B`` (arb_mat N x N), ``gamma``
        (arb_mat N x 1); or None if ``H`` cannot be proven invertible on the box.
        """
        fl = _flint()
        arb, arb_mat = fl.arb, fl.arb_mat
        n = self.n
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        mid = np.where(hi > lo, 0.5 * (lo + hi), lo)
        gens, m = self._gens(lo, hi)
        vel = gens[2 * n:]
        cache: dict = {}
        Hinv = self.inertia_inverse(gens, m, cache)
        if Hinv is None:
            return None
        dims = []
        if mean_value:
            gens_c, m_c = self._gens(mid, mid)
            cache_c: dict = {}
            Hinv_c = self.inertia_inverse(gens_c, m_c, cache_c)
            if Hinv_c is None:
                return None
            for d in self.q_dims:
                if hi[d] > lo[d]:
                    delta = _arb_interval(arb, float(lo[d]), float(hi[d])) - arb(float(mid[d]))
                    dims.append((d, delta, self._mat(self.polys["dMcs"][d], gens, m, cache)))
            if hi[3 * n] > lo[3 * n]:
                delta = _arb_interval(arb, float(lo[3 * n]), float(hi[3 * n])) - arb(float(mid[3 * n]))
                dims.append((-1, delta, self._mat(self.polys["Mcs"], gens, m, cache, part="dm")))

        def enclose_product(name, polys, dpolys):
            X = self._mat(polys, gens, m, cache) if polys is not None else None
            F = Hinv * X if X is not None else Hinv
            if not dims:
                return F
            Fc = Hinv_c * self._mat(polys, gens_c, m_c, cache_c) if polys is not None else Hinv_c
            acc = Fc
            for d, delta, dH in dims:
                if polys is None:
                    dX = -(dH * F)
                elif d >= 0:
                    dX = self._mat(dpolys[d], gens, m, cache) - dH * F
                else:
                    dX = self._mat(polys, gens, m, cache, part="dm") - dH * F
                acc = acc + (Hinv * dX) * delta
            return _intersect_mat(arb_mat, acc, F)

        Hinv_t = enclose_product("Hinv", None, None)
        zero = arb_mat(n, n)
        Psi2 = -arb_mat([[self.motors["r"] if i == j else arb(0) for j in range(n)] for i in range(n)])
        Psi1 = arb_mat(n, n)
        for name in ("X2p", "X1"):
            for v, (polys, dpolys) in self.polys[name].items():
                F = enclose_product(name, polys, dpolys)
                w = arb(1)
                for g, k in enumerate(v):
                    if k:
                        w = w * _pow_tight(vel[g], k)
                if name == "X2p":
                    Psi2 = Psi2 - F * w
                else:
                    Psi1 = Psi1 - F * w
        polys, dpolys = self.polys["RLG"]
        gamma = -enclose_product("RLG", polys, dpolys)
        Ku = arb_mat([[self.motors["K_u"][i] if i == j else arb(0) for j in range(n)] for i in range(n)])
        del zero
        return {"Hinv": Hinv_t, "Psi1": Psi1, "Psi2": Psi2, "B": Hinv_t * Ku, "gamma": gamma}

    def box_enclosure(self, lo: np.ndarray, hi: np.ndarray, ev: dict | None = None) -> BoxEnclosure | None:
        """The :class:`BoxEnclosure` of the box ``[lo, hi]`` (None if H is not provably invertible)."""
        if ev is None:
            ev = self.evaluate(lo, hi)
        if ev is None:
            return None
        n = self.n
        A_lo = np.zeros((3 * n, 3 * n))
        A_hi = np.zeros((3 * n, 3 * n))
        B_lo = np.zeros((3 * n, n))
        B_hi = np.zeros((3 * n, n))
        c_lo = np.zeros(3 * n)
        c_hi = np.zeros(3 * n)
        H_lo = np.zeros((n, n))
        H_hi = np.zeros((n, n))
        for i in range(n):
            A_lo[3 * i, 3 * i + 1] = A_hi[3 * i, 3 * i + 1] = 1.0
            A_lo[3 * i + 1, 3 * i + 2] = A_hi[3 * i + 1, 3 * i + 2] = 1.0
            for j in range(n):
                A_lo[3 * i + 2, 3 * j + 1], A_hi[3 * i + 2, 3 * j + 1] = _lo_hi(ev["Psi1"][i, j])
                A_lo[3 * i + 2, 3 * j + 2], A_hi[3 * i + 2, 3 * j + 2] = _lo_hi(ev["Psi2"][i, j])
                B_lo[3 * i + 2, j], B_hi[3 * i + 2, j] = _lo_hi(ev["B"][i, j])
                H_lo[i, j], H_hi[i, j] = _lo_hi(ev["Hinv"][i, j])
            c_lo[3 * i + 2], c_hi[3 * i + 2] = _lo_hi(ev["gamma"][i, 0])
        return BoxEnclosure(np.array(lo, float), np.array(hi, float), A_lo, A_hi, B_lo, B_hi, c_lo, c_hi,
                            H_lo, H_hi)


def require_dh(robot) -> None:
    """ConfigError unless ``robot`` is written as a D-H table: the interval closed forms are built from one."""
    if robot.kinematics != "dh":
        raise ConfigError(f"--bounds-method interval: robot {robot.name!r} has joint placements (URDF form); the "
                          "interval closed forms are built from a D-H table (use --bounds-method sampled, an estimate)")


def interval_kernel(model) -> IntervalKernel:
    """Build (sympy closed forms, then arb coefficients) the interval evaluator of ``model``.

    The closed forms are cached per geometry for the process; building them takes about a second
    for a 3-joint arm.
    """
    if model.gravity_form != "additive":
        raise ConfigError("interval enclosures support the additive gravity form only")
    require_dh(model.robot)
    arb = _flint().arb
    n = model.n
    base, unit = model.params(0.0), model.params(1.0)
    dh = np.ascontiguousarray(base.dh, dtype=float)
    grav = np.ascontiguousarray(base.gravity, dtype=float)
    M_terms, bias_terms, geo_values = _symbolic_polys(dh.tobytes(), grav.tobytes(), n)
    geo_arb = {}
    for name, (kind, val) in geo_values.items():
        x = arb(val)
        geo_arb[name] = x.cos() if kind == "cos" else x.sin() if kind == "sin" else x

    def pivec(p):
        v = []
        for i in range(n):
            I = p.inertia_origin[i]
            v += [p.mass[i], *p.first_moment[i], I[0, 0], I[0, 1], I[0, 2], I[1, 1], I[1, 2], I[2, 2]]
        return [arb(float(x)) for x in v]

    pi0 = pivec(base)
    pi_unit = pivec(unit)
    dpi = [u - b for u, b in zip(pi_unit, pi0)]  # exact difference of the two float sets, in arb
    pad = (0,) * n  # qdd exponents

    def to_poly(terms: dict) -> dict:
        out = {}
        for mon, lst in terms.items():
            a = arb(0)
            b = arb(0)
            for rat, k, gp in lst:
                g = _sympy_number_to_arb(arb, rat)
                for nm, pw in gp.items():
                    for _ in range(pw):
                        g = g * geo_arb[nm]
                a += g * pi0[k]
                b += g * dpi[k]
            out[tuple(mon) + pad] = (a, b)
        return _reduce_trig(out, n)

    Mp = [[None] * n for _ in range(n)]
    for i in range(n):
        for j in range(i, n):
            Mp[i][j] = Mp[j][i] = to_poly(M_terms[(i, j)])
    bias = [to_poly(t) for t in bias_terms]
    zero = (0,) * n
    G = [_select_qd(b, n, zero) for b in bias]
    pairs = [(k, mm) for k in range(n) for mm in range(k, n)]
    # D[i][col(k, m)]: coefficient of qd_k qd_m in the bias
    D = []
    for i in range(n):
        row = []
        for k, mm in pairs:
            e = [0] * n
            e[k] += 1
            e[mm] += 1
            row.append(_select_qd(bias[i], n, tuple(e)))
        D.append(row)
    qd_idx = [2 * n + k for k in range(n)]
    qdd_idx = [3 * n + k for k in range(n)]

    def time_derivative(p):  # sum_k qd_k dp/dq_k
        out: dict = {}
        for k in range(n):
            out = _padd(out, _pshift(_pdq(p, k, n), qd_idx[k]))
        return out

    def times_V(Drow, idx):  # (D V(v))[i, m] = sum_{k <= m} D[i, col(k, m)] v_k
        out = [dict() for _ in range(n)]
        for c_, (k, mm) in enumerate(pairs):
            out[mm] = _padd(out[mm], _pshift(Drow[c_], idx[k]))
        return out

    Dd = [[time_derivative(p) for p in row] for row in D]
    Mdot = [[time_derivative(Mp[i][j]) for j in range(n)] for i in range(n)]
    Dbar = [times_V(D[i], qd_idx) for i in range(n)]
    DdV = [times_V(Dd[i], qd_idx) for i in range(n)]
    DVa = [times_V(D[i], qdd_idx) for i in range(n)]
    Gq = [[_pdq(G[i], j, n) for j in range(n)] for i in range(n)]
    mo = model.motors
    motors = {k: [arb(float(v)) for v in getattr(mo, k)] for k in ("J_r", "B_r", "R_L", "K_E", "K_u")}
    motors["r"] = arb(float(mo.R_L[0]))
    z4 = (0,) * (4 * n)
    X2p, X1 = [], []
    for i in range(n):
        r2, r1 = [], []
        dRL = motors["R_L"][i] - motors["r"]
        for j in range(n):
            x2 = _padd(Mdot[i][j], Dbar[i][j])
            x1 = _padd(_padd(_padd(_pscale(Dbar[i][j], motors["R_L"][i]), DdV[i][j]), DVa[i][j]), Gq[i][j])
            if not dRL.is_zero():  # (R_L - r) H; exactly zero when all R_L are equal
                x2 = _padd(x2, Mp[i][j], scale=dRL)
            if i == j:
                x2 = _padd(x2, {z4: (dRL * motors["J_r"][i] + motors["B_r"][i], arb(0))})
                x1 = _padd(x1, {z4: (motors["R_L"][i] * motors["B_r"][i] + motors["K_E"][i], arb(0))})
            r2.append(x2)
            r1.append(x1)
        X2p.append(r2)
        X1.append(r1)
    dep = np.zeros(n, dtype=bool)
    for pol in [Mp[i][j] for i in range(n) for j in range(n)] + G:
        for e in pol:
            for i in range(n):
                if e[i] or e[n + i]:
                    dep[i] = True
    q_dims = [int(d) for d in np.flatnonzero(dep)]

    def by_velocity(mat):
        """{velocity exponents (2N,): (N x M polys over (c, s), {d: their d/dq_d})}."""
        rows, cols = len(mat), len(mat[0])
        keys = sorted({e[2 * n:] for row in mat for p in row for e in p})
        out = {}
        for v in keys:
            part = [[{e[:2 * n] + (0,) * (2 * n): ab for e, ab in mat[i][j].items() if e[2 * n:] == v}
                     for j in range(cols)] for i in range(rows)]
            out[v] = (PolyMatrix(part), {d: PolyMatrix([[_pdq(part[i][j], d, n) for j in range(cols)]
                                                        for i in range(rows)]) for d in q_dims})
        return out

    RLG = [[_pscale(G[i], motors["R_L"][i])] for i in range(n)]
    polys = {
        "Mcs": PolyMatrix(Mp),
        "dMcs": {d: PolyMatrix([[_pdq(Mp[i][j], d, n) for j in range(n)] for i in range(n)]) for d in q_dims},
        "X2p": by_velocity(X2p),
        "X1": by_velocity(X1),
        "RLG": (PolyMatrix(RLG), {d: PolyMatrix([[_pdq(RLG[i][0], d, n)] for i in range(n)]) for d in q_dims}),
    }
    return IntervalKernel(n=n, polys=polys, motors=motors, q_dependent=dep,
                          offsets=np.asarray(dh[:, 3], float))


# -------------------------------------------------------------------------------------------------
# branch and bound
# -------------------------------------------------------------------------------------------------
def _entry_index(n: int) -> dict[str, np.ndarray]:
    """Positions of the checked entries in the flat vector of :func:`_flat_values` by group."""
    ii = np.arange(n)
    groups = {}
    off = 0
    for name in ("Psi1", "Psi2", "B"):
        idx = off + np.arange(n * n).reshape(n, n)
        groups[f"{name}_diag"] = idx[ii, ii]
        groups[f"{name}_off"] = idx[~np.eye(n, dtype=bool)]
        off += n * n
    groups["gamma"] = off + ii
    off += n
    idx = off + np.arange(n * n).reshape(n, n)
    groups["Hinv_diag"] = idx[ii, ii]
    groups["Hinv_off"] = idx[~np.eye(n, dtype=bool)]
    return groups


def _flat_values(n: int, A, B, c, Hinv) -> np.ndarray:
    """(..., 3 N^2 + N + N^2): Psi_1, Psi_2, B_theta (row-major), gamma, H^-1 from model-B arrays."""
    rows = np.arange(2, 3 * n, 3)
    P1 = A[..., rows, :][..., 1::3]
    P2 = A[..., rows, :][..., 2::3]
    Bt = B[..., rows, :]
    g = c[..., rows]
    lead = A.shape[:-2]
    return np.concatenate([P1.reshape(lead + (-1,)), P2.reshape(lead + (-1,)), Bt.reshape(lead + (-1,)),
                           g.reshape(lead + (-1,)), Hinv.reshape(lead + (-1,))], axis=-1)


def _box_flat(n: int, be: BoxEnclosure) -> tuple[np.ndarray, np.ndarray]:
    return (_flat_values(n, be.A_lo, be.B_lo, be.c_lo, be.Hinv_lo),
            _flat_values(n, be.A_hi, be.B_hi, be.c_hi, be.Hinv_hi))


class _Reference:
    """The sampled range of every entry (float kernel), widened as new points are evaluated."""

    def __init__(self, model, Z: np.ndarray, rel_tol: float, floor_rel: float, abs_floor: float):
        self.model = model
        self.n = model.n
        self.rel_tol, self.floor_rel, self.abs_floor = rel_tol, floor_rel, abs_floor
        V = _flat_values(self.n, *_model_b_points(model, Z))
        self.lo, self.hi = V.min(axis=0), V.max(axis=0)
        self.count = Z.shape[0]

    def add(self, Z: np.ndarray) -> None:
        if Z.size == 0:
            return
        V = _flat_values(self.n, *_model_b_points(self.model, np.atleast_2d(Z)))
        self.lo = np.minimum(self.lo, V.min(axis=0))
        self.hi = np.maximum(self.hi, V.max(axis=0))
        self.count += V.shape[0]

    @property
    def allowance(self) -> np.ndarray:
        rng = self.hi - self.lo
        scale = np.maximum(np.abs(self.lo), np.abs(self.hi))
        return self.rel_tol * np.maximum(np.maximum(rng, self.floor_rel * scale), self.abs_floor)

    def overshoot(self, be: BoxEnclosure | None) -> np.ndarray:
        """Per entry: how far the box's intervals stick out of the sampled range, / allowance."""
        if be is None:
            return np.full(self.lo.shape, np.inf)
        lo, hi = _box_flat(self.n, be)
        over = np.maximum(np.maximum(hi - self.hi, self.lo - lo), 0.0)
        return over / self.allowance


def _candidate_dims(kernel: IntervalKernel, lo: np.ndarray, hi: np.ndarray) -> list[int]:
    """The angles M and G depend on and the payload (the velocity monomials multiply mean-value
    enclosures once each, so splitting qd, qdd gains little), where the box has width."""
    n = kernel.n
    dims = kernel.q_dims + [3 * n]
    return [d for d in dims if hi[d] > lo[d]]


def enclose(model, region: OperatingRegion, **opts) -> Enclosure:
    """Proven enclosure of model B over ``region`` (see :func:`_enclose` for the options).

    Parameters
    ----------
    model : IntegratedModel
        Additive gravity form.
    region : OperatingRegion
        The box ``z = (q (N), qd (N), qdd (N), payload)``: rad, rad/s, rad/s^2, kg.
    **opts
        ``rel_tol`` (0.05), ``floor_rel`` (0.01), ``abs_floor`` (1e-12), ``max_boxes`` (4000),
        ``samples`` (4000), ``seed`` (0), ``max_seconds`` (None), ``kernel`` (None).

    Returns
    -------
    Enclosure
        ``method='interval'``, ``rigorous=True``.
    """
    return _enclose(model, region, **opts)[0]


def _enclose(model, region: OperatingRegion, *, rel_tol: float = 0.05, floor_rel: float = 0.01,
            abs_floor: float = 1e-12, max_boxes: int = 4000, samples: int = 4000, seed: int = 0,
            max_seconds: float | None = None, kernel: IntervalKernel | None = None) -> Enclosure:
    """Proven enclosure of model B over ``region`` by interval arithmetic and branch and bound.

    Parameters
    ----------
    model : IntegratedModel
        Additive gravity form.
    region : OperatingRegion
        The box ``z = (q (N), qd (N), qdd (N), payload)``: rad, rad/s, rad/s^2, kg.
    rel_tol : float
        A sub-box is accepted when none of its intervals (Psi_1, Psi_2, B_theta, gamma, H^-1 entries)
        sticks out of the range sampled over the whole region by more than ``rel_tol`` times that range
        (on either side), so the hull's widths exceed the sampled ones by at most ``2 rel_tol``.
    floor_rel : float
        The range used above is at least ``floor_rel`` times the entry's largest magnitude (entries that
        hardly vary).
    abs_floor : float
        Absolute floor of that range (entries that are zero everywhere).
    max_boxes : int
        Largest number of sub-boxes; when it is reached, the remaining boxes are kept as they are (still
        rigorous, only looser: ``stats['converged']`` is then False).
    samples : int
        Uniform random points of the region (plus its corners) for the sampled reference ranges; the
        midpoints of every evaluated sub-box are added as the search goes.
    seed : int
        Seed of the sampling (the partition is deterministic for a given seed).
    max_seconds : float, optional
        Stop splitting after this wall time (as for ``max_boxes``).
    kernel : IntervalKernel, optional
        A prebuilt evaluator (:func:`interval_kernel`), e.g. to reuse its closed forms.

    Returns
    -------
    (Enclosure, list of dict)
        The enclosure (``method='interval'``, ``rigorous=True``) and, per box, the arb enclosures of
        :meth:`IntervalKernel.evaluate`. ``stats``: ``n_boxes``, ``rel_tol``, ``converged``,
        ``worst_overshoot`` (largest overshoot of a box interval beyond the sampled range, in units of
        the range), ``hull_overestimation`` (per entry group, the largest ``(hull width - sampled
        width) / sampled width``), ``time_s``, ``evaluations``, ``n_samples``.

    Raises
    ------
    ConfigError
        If the region and the model disagree, or the options are out of range.
    """
    if region.n != model.n:
        raise ConfigError(f"enclose: region has {region.n} joints, model has {model.n}")
    if not (rel_tol > 0.0 and max_boxes >= 1 and samples >= 1 and floor_rel >= 0.0 and abs_floor > 0.0):
        raise ConfigError("enclose: need rel_tol > 0, floor_rel >= 0, abs_floor > 0, max_boxes >= 1, samples >= 1")
    t0 = time.perf_counter()
    kernel = interval_kernel(model) if kernel is None else kernel
    n = model.n
    rng = np.random.default_rng(seed)
    ref = _Reference(model, np.vstack([region.sample(rng, samples), region.corners(rng),
                                       region.lower, region.upper]), rel_tol, floor_rel, abs_floor)
    evaluations = 0

    def evaluate(lo, hi):
        nonlocal evaluations
        evaluations += 1
        ev = kernel.evaluate(lo, hi)
        be = None if ev is None else kernel.box_enclosure(lo, hi, ev)
        if be is not None:
            evs[id(be)] = ev
        return be

    evs: dict = {}
    lo0, hi0 = region.lower.copy(), region.upper.copy()
    active = [(lo0, hi0, evaluate(lo0, hi0))]
    ref.add(0.5 * (lo0 + hi0))
    final: list[BoxEnclosure] = []
    converged = True
    while active:
        scores = [float(ref.overshoot(be).max()) for _, _, be in active]
        k = int(np.argmax(scores))
        if scores[k] <= 1.0:
            break
        lo, hi, be = active.pop(k)
        out_of_budget = len(final) + len(active) + 2 > max_boxes or (
            max_seconds is not None and time.perf_counter() - t0 > max_seconds)
        if out_of_budget:
            if be is None:
                raise DesignError("enclose: H(q) could not be proven invertible on a sub-box within the box "
                                  "budget; raise max_boxes")
            final.append(be)
            converged = False
            continue
        over = ref.overshoot(be)
        bad = over > 1.0
        allow = ref.allowance
        best = None
        mids = []
        for d in _candidate_dims(kernel, lo, hi):
            (l1, h1), (l2, h2) = split_box(lo, hi, d)
            e1, e2 = evaluate(l1, h1), evaluate(l2, h2)
            mids += [0.5 * (l1 + h1), 0.5 * (l2 + h2)]
            if e1 is None or e2 is None:
                score = np.inf
            else:
                w = [np.subtract(*_box_flat(n, e)[::-1]) for e in (e1, e2)]
                score = float(np.sum(np.maximum(w[0], w[1])[bad] / allow[bad])) if np.any(bad) else 0.0
            if best is None or score < best[0]:
                best = (score, [(l1, h1, e1), (l2, h2, e2)])
        if best is None:  # a degenerate box that still overshoots: cannot be refined
            final.append(be)
            converged = False
            continue
        if np.isinf(best[0]):  # H not provably invertible: split the widest dimension relative to the region
            span = np.where(hi0 > lo0, hi0 - lo0, 1.0)
            dims = _candidate_dims(kernel, lo, hi)
            d = dims[int(np.argmax([(hi[j] - lo[j]) / span[j] for j in dims]))]
            best = (np.inf, [(l, h, evaluate(l, h)) for l, h in split_box(lo, hi, d)])
        ref.add(np.array(mids))
        active.extend(best[1])
    for lo, hi, be in active:
        if be is None:
            raise DesignError("enclose: H(q) could not be proven invertible on a sub-box")
        final.append(be)
    stats = _stats(n, ref, final)
    stats.update({"rel_tol": rel_tol, "floor_rel": floor_rel, "max_boxes": max_boxes, "converged": converged,
                  "evaluations": evaluations, "n_samples": int(ref.count), "seed": seed,
                  "time_s": time.perf_counter() - t0})
    enc = Enclosure(region=region, boxes=tuple(final), method="interval", rigorous=True,
                    robot_name=model.robot.name, stats=stats)
    return enc, [evs[id(b)] for b in final]


def _stats(n: int, ref: _Reference, boxes: list[BoxEnclosure]) -> dict:
    lo = np.min([_box_flat(n, b)[0] for b in boxes], axis=0)
    hi = np.max([_box_flat(n, b)[1] for b in boxes], axis=0)
    s_w = ref.hi - ref.lo
    over = np.max([ref.overshoot(b) for b in boxes], axis=0)
    floor = ref.allowance / ref.rel_tol
    rel = (hi - lo - s_w) / np.maximum(s_w, floor)
    groups = _entry_index(n)
    return {"n_boxes": len(boxes), "worst_overshoot": float(over.max() * ref.rel_tol),
            "hull_overestimation": {g: float(rel[idx].max()) for g, idx in groups.items() if idx.size},
            "hull_overestimation_max": float(rel.max())}


# -------------------------------------------------------------------------------------------------
def decompose_interval(model, region: OperatingRegion, *, enclosure: Enclosure | None = None,
                       matching_points: int = 200, reference_samples: int = 2000, **opts):
    """The :class:`~manipctl.decomposition.bounds.Decomposition` of model B with proven intervals.

    Every interval (``a``, ``a_inter``, ``b``, ``b_inter``, ``gamma``, ``ratio_a``, ``ratio_b``,
    ``ratio_gamma``, ``h_ratio``) is the hull over the sub-boxes of :func:`enclose` of a rigorous
    per-box interval: the ratios by ball division on each box (``(Psi_k)_ii / (B_theta)_ii`` etc.),
    ``h_ratio`` per box with the midpoints ``abar = a.mid``, ``bbar = b.mid``, ``rbar = ratio_a.mid``
    fixed as in :func:`~manipctl.decomposition.bounds.decompose`. Nothing is inflated
    (``inflation = 0``); ``bounds_method='interval'``, ``rigorous=True`` and the enclosure is kept in
    ``enclosure``.

    Parameters
    ----------
    model : IntegratedModel
    region : OperatingRegion
    enclosure : Enclosure, optional
        A rigorous enclosure of ``model`` over ``region`` to reuse (its boxes are re-evaluated for the
        ratios); otherwise :func:`enclose` is called with ``opts``.
    matching_points : int
        Random points of the region for ``matching_residual`` and ``model_a_unmatched`` (diagnostics,
        sampled as in ``decompose``).
    reference_samples : int
        Random points whose float-kernel coefficients are stored in ``samples_*`` (the raw samples the
        centralized design reads; not used for any interval).
    **opts
        Options of :func:`enclose` (``seed`` also seeds the two samplings above).

    Raises
    ------
    DesignError
        If some proven ``b_i`` interval reaches 0 (the input gain is not provably sign-definite).
    """
    from manipctl.decomposition.bounds import Decomposition, Interval, _matching
    from manipctl.dynamics.modelb import coefficients_batch

    arb = _flint().arb
    n = model.n
    if enclosure is None:
        enclosure, evs = _enclose(model, region, **opts)
    else:
        if not enclosure.rigorous or enclosure.region != region:
            raise ConfigError("decompose_interval: enclosure must be rigorous and of the same region")
        kernel = opts.get("kernel") or interval_kernel(model)
        evs = [kernel.evaluate(b.z_lo, b.z_hi) for b in enclosure.boxes]
        if any(e is None for e in evs):
            raise DesignError("decompose_interval: H not provably invertible on a box of the enclosure")
    boxes = enclosure.boxes
    ii = np.arange(n)
    off = ~np.eye(n, dtype=bool)

    def hull(items):
        lo = np.min([x[0] for x in items], axis=0)
        hi = np.max([x[1] for x in items], axis=0)
        return lo, hi

    def a3(be, which):  # (N, N, 3) lo or hi of A3[i, j, k] = (Psi_k)_ij
        A = be.A_lo if which == 0 else be.A_hi
        return np.stack([A[2::3, 0::3] * 0.0, A[2::3, 1::3], A[2::3, 2::3]], axis=2)

    A3lo, A3hi = hull([(a3(b, 0), a3(b, 1)) for b in boxes])
    Blo, Bhi = hull([(b.B_lo[2::3], b.B_hi[2::3]) for b in boxes])
    glo, ghi = hull([(b.c_lo[2::3], b.c_hi[2::3]) for b in boxes])
    if np.any(Blo[ii, ii] <= 0.0):
        raise DesignError("decompose_interval: a proven b_i interval reaches 0 "
                          f"(b_min = {Blo[ii, ii].tolist()}); the input gain is not provably sign-definite")

    def ratios(ev):
        b = [ev["B"][i, i] for i in range(n)]
        ra = np.zeros((n, 3, 2))
        rb = np.zeros((n, n, 2))
        rg = np.zeros((n, 2))
        for i in range(n):
            for k, P in ((1, ev["Psi1"]), (2, ev["Psi2"])):
                ra[i, k] = _lo_hi(P[i, i] / b[i])
            for j in range(n):
                if j != i:
                    rb[i, j] = _lo_hi(ev["B"][i, j] / b[i])
            rg[i] = _lo_hi(ev["gamma"][i, 0] / b[i])
        return ra, rb, rg

    per_box = [ratios(ev) for ev in evs]
    ra_lo, ra_hi = hull([(r[0][..., 0], r[0][..., 1]) for r in per_box])
    rb_lo, rb_hi = hull([(r[1][..., 0], r[1][..., 1]) for r in per_box])
    rg_lo, rg_hi = hull([(r[2][..., 0], r[2][..., 1]) for r in per_box])
    a = Interval(A3lo[ii, ii, :], A3hi[ii, ii, :])
    b = Interval(Blo[ii, ii], Bhi[ii, ii])
    ratio_a = Interval(ra_lo, ra_hi)
    rbar, bbar, abar = ratio_a.mid, b.mid, a.mid

    def h_box(ev):
        out = np.zeros((n, 3, 2))
        for i in range(n):
            bi = ev["B"][i, i]
            bb = arb(float(bbar[i]))
            for k, P in ((1, ev["Psi1"]), (2, ev["Psi2"])):
                h = (P[i, i] - arb(float(abar[i, k])) - (bi - bb) * arb(float(rbar[i, k]))) / bb
                out[i, k] = _lo_hi(h)
            # k = 0: a_i0 = 0 and ratio 0 in the additive form, so abar = rbar = 0 and h = 0 exactly
        return out

    hb = [h_box(ev) for ev in evs]
    h_lo, h_hi = hull([(h[..., 0], h[..., 1]) for h in hb])
    seed = int(opts.get("seed", 0))
    rng = np.random.default_rng(seed + 1)
    Zm = region.sample(rng, matching_points)
    match_res, a_unmatched = _matching(model, Zm)
    Zs = np.vstack([region.sample(rng, reference_samples), region.corners(rng)])
    A3s, Bs, gs = coefficients_batch(model, Zs)
    st = enclosure.stats
    note = (f"bounds proven by interval arithmetic (python-flint arb) over {enclosure.n_boxes} sub-boxes, "
            f"rel_tol {st.get('rel_tol')}, converged {st.get('converged')}")
    return Decomposition(
        robot_name=model.robot.name, n=n, region=region, gravity_form=model.gravity_form,
        a=a, a_inter=Interval(A3lo * off[:, :, None], A3hi * off[:, :, None]), b=b,
        b_inter=Interval(Blo * off, Bhi * off), gamma=Interval(glo, ghi), ratio_a=ratio_a,
        ratio_b=Interval(rb_lo * off, rb_hi * off), ratio_gamma=Interval(rg_lo, rg_hi),
        h_ratio=Interval(h_lo, h_hi), matching_residual=match_res, model_a_unmatched=a_unmatched,
        n_samples=int(st.get("n_samples", 0)), inflation=0.0, seed=seed, polished=False, notes=(note,),
        joint_names=tuple(model.robot.joint_names), samples_z=_ro(Zs), samples_A3=_ro(A3s),
        samples_B=_ro(Bs), samples_gamma=_ro(gs), bounds_method="interval", rigorous=True,
        enclosure=enclosure)


def _ro(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.setflags(write=False)
    return arr
