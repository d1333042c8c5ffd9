"""Proven enclosures of model B's jerk rows and of their Jacobian over a box (interval arithmetic).

Model B's jerk rows (:mod:`manipctl.decomposition.interval`, module docstring) are

    f(x, u, m) = Psi_1 qd + Psi_2 qdd + B_theta u + gamma = -r qdd + H^-1 N,
    N(x, u, m) = -X_1 qd - X_2' qdd - R_L G + K_u u,

with ``H = M(q, m) + diag(J_r)`` and ``X_1``, ``X_2'`` the bracketed matrices of Psi_1 and Psi_2 there: every
entry of ``N`` and ``H`` is a polynomial in ``c_i, s_i, qd, qdd`` whose coefficients are affine in the payload
``m``. The derivatives are therefore exact polynomials too, and

    df/dq_d   = H^-1 (dN/dq_d - dH/dq_d F),     F = H^-1 N,
    df/dqd_k  = H^-1 dN/dqd_k,
    df/dqdd_k = -r e_k + H^-1 dN/dqdd_k,
    df/dm     = H^-1 (dN/dm - dH/dm F).

:class:`JerkInterval` evaluates them in python-flint ``arb`` ball arithmetic (outward rounding) over a box of
``(q, qd, qdd, m)`` and an interval vector of ``u``: each returned interval contains the exact value at every
point of the box, for the exact real-number model whose data are the robot file's floats. Over a small box
the enclosure's width is of the order of the box's width (no branch and bound is done here: the callers
choose the boxes).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from manipctl.decomposition.interval import (IntervalKernel, PolyMatrix, _arb_interval, _flint, _lo_hi, _padd,
                                             _pdq, _pscale, _pshift)

__all__ = ["JerkInterval", "jerk_interval"]


def _pdv(p: dict, g: int) -> dict:
    """``dp/dx_g`` for a plain generator ``x_g`` (a velocity or acceleration)."""
    out: dict = {}
    for e, (a, b) in p.items():
        k = e[g]
        if k:
            e2 = list(e)
            e2[g] -= 1
            out = _padd(out, {tuple(e2): (a * k, b * k)})
    return out


def _deriv(p: dict, c: int, n: int) -> dict:
    """``dp/dx_c`` for the model-B state component ``c = 3 j + order`` (angle, velocity, acceleration)."""
    j, order = divmod(c, 3)
    return _pdq(p, j, n) if order == 0 else _pdv(p, (1 + order) * n + j)


def _recombine(split: dict, n: int, i: int, j: int) -> dict:
    """Entry (i, j) of a matrix stored by velocity monomials (:func:`interval_kernel`'s ``by_velocity``)
    as one polynomial over the 4N generators."""
    out: dict = {}
    for v, (part, _) in split.items():
        for e, ab in part[i][j].items():
            out = _padd(out, {tuple(e[:2 * n]) + tuple(v): ab})
    return out


@dataclass
class JerkInterval:
    """Interval evaluator of model B's jerk rows and their derivatives (built by :func:`jerk_interval`).

    Attributes
    ----------
    kernel : IntervalKernel
        The model-B closed forms (H, its angle derivatives, the motor constants).
    N0 : list of dict
        ``N`` without the input term, one polynomial per joint.
    dN0 : list of list of dict
        ``dN0[i][c]``: derivative of ``N0[i]`` by the model-B state component ``c`` (layout ``3 j + order``,
        order 0 = angle, 1 = velocity, 2 = acceleration).
    d2N0 : list of dict
        ``d2N0[i][(a, b)]`` (a <= b): second derivatives of ``N0[i]`` by state components.
    d2M : dict
        ``d2M[(a, b)]`` (angles a <= b on which M depends): ``d^2 M / dq_a dq_b`` as polynomials.
    """

    kernel: IntervalKernel
    N0: list
    dN0: list
    d2N0: list | None = None
    d2M: dict | None = None

    def __post_init__(self):
        # the same polynomials as N x 1 matrices, each evaluated as one product (interval.PolyMatrix)
        n = len(self.N0)
        self._N0m = PolyMatrix([[p] for p in self.N0])
        self._dN0m = [PolyMatrix([[self.dN0[i][c]] for i in range(n)]) for c in range(3 * n)]
        self._d2N0m = None if self.d2N0 is None else {
            key: PolyMatrix([[self.d2N0[i][key]] for i in range(n)]) for key in self.d2N0[0]}

    @property
    def n(self) -> int:
        return self.kernel.n

    def evaluate(self, lo, hi, u_lo, u_hi, *, jacobian: bool = True) -> dict | None:
        """Ball enclosures over the box ``[lo, hi]`` (kernel layout ``q, qd, qdd, m``: 3N + 1) and the input
        box ``[u_lo, u_hi]`` (N): ``f`` (N), ``dfdm`` (N), ``B`` (N x N, ``H^-1 K_u``) and, with ``jacobian``,
        ``J`` (N x 3N, model-B column layout). Each value is a list (of lists) of arb balls; None if ``H``
        cannot be proven invertible on the box."""
        fl = _flint()
        arb, arb_mat = fl.arb, fl.arb_mat
        K = self.kernel
        n = self.n
        gens, m = K._gens(np.asarray(lo, float), np.asarray(hi, float))
        cache: dict = {}
        Hinv = K.inertia_inverse(gens, m, cache)
        if Hinv is None:
            return None
        u = [_arb_interval(arb, float(a), float(b)) for a, b in zip(u_lo, u_hi)]
        Ku = K.motors["K_u"]
        S0, Ndm = K.pair_mats(self._N0m, gens, cache)
        N = arb_mat([[S0[i, 0] + m * Ndm[i, 0] + Ku[i] * u[i]] for i in range(n)])
        F = Hinv * N
        qdd = gens[3 * n:]
        r = K.motors["r"]
        f = [-r * qdd[i] + F[i, 0] for i in range(n)]
        Hdm = K._mat(K.polys["Mcs"], gens, m, cache, part="dm")
        dfdm = Hinv * (Ndm - Hdm * F)
        out = {"f": f, "dfdm": [dfdm[i, 0] for i in range(n)], "F": F, "Hinv": Hinv, "Hdm": Hdm, "dfdm_mat": dfdm,
               "B": [[Hinv[i, j] * Ku[j] for j in range(n)] for i in range(n)]}
        if not jacobian:
            return out
        dMcs = K.polys["dMcs"]
        Fd = {}
        for c in range(3 * n):
            j, order = divmod(c, 3)
            S0, S1 = K.pair_mats(self._dN0m[c], gens, cache)
            col = arb_mat([[S0[i, 0] + m * S1[i, 0]] for i in range(n)])
            if order == 0 and j in dMcs:
                col = col - K._mat(dMcs[j], gens, m, cache) * F
            Fd[c] = Hinv * col
        J = self._jacobian(Fd)
        out["J"] = J
        return out


    def _jacobian(self, Fd: dict) -> list:
        """``J`` (N x 3N arb balls) from the state derivatives ``Fd[c]`` of ``F = H^-1 N``: ``df/dx_c = F_c``,
        and ``-r`` more on each joint's own acceleration column."""
        n = self.n
        r = self.kernel.motors["r"]
        return [[Fd[c][i, 0] - r if (c % 3 == 2 and c // 3 == i) else Fd[c][i, 0] for c in range(3 * n)]
                for i in range(n)]

    def jacobian_centred(self, lo, hi, u_lo, u_hi) -> list | None:
        """Enclosure of ``J = df/dx`` over the box (as :meth:`evaluate`) in the centred (mean-value) form::

            J_a(z, u) in J_a(z^, u^) + sum_b F_ab(box) (z_b - z^_b),

        with ``z^, u^`` the box's middle, the sum over every state component, the payload and the inputs, and
        the second derivatives of ``F = H^-1 N``::

            F_ab = H^-1 (N_ab - H_ab F - H_a F_b - H_b F_a)

        (``H_u = 0``, ``N_u = K_u``, ``N_mm = H_mm = 0``) enclosed over the box; intersected with the direct
        enclosure of :meth:`evaluate`. Its overestimation shrinks with the square of the box's width where the
        direct form's shrinks with the width. Returns N x 3N arb balls, or None if ``H`` is not provably
        invertible."""
        fl = _flint()
        arb, arb_mat = fl.arb, fl.arb_mat
        K = self.kernel
        n = self.n
        M3 = 3 * n
        lo = np.asarray(lo, float)
        hi = np.asarray(hi, float)
        u_lo = np.asarray(u_lo, float)
        u_hi = np.asarray(u_hi, float)
        mid, umid = 0.5 * (lo + hi), 0.5 * (u_lo + u_hi)
        direct = self.evaluate(lo, hi, u_lo, u_hi, jacobian=False)
        centre = self.evaluate(mid, mid, umid, umid)
        if direct is None or centre is None:
            return None
        gens, m = K._gens(lo, hi)
        cache: dict = {}
        Hinv, F = direct["Hinv"], direct["F"]
        dMcs = K.polys["dMcs"]

        def vec(pm):  # N x 1 of S0 + m S1 and of S1
            S0, S1 = K.pair_mats(pm, gens, cache)
            return arb_mat([[S0[i, 0] + m * S1[i, 0]] for i in range(n)]), S1

        def mat(polys, part="value"):
            return K._mat(polys, gens, m, cache, part=part)

        # first derivatives over the box: dims = state components, then 'm', then inputs
        dims = list(range(M3)) + ["m"] + [("u", j) for j in range(n)]
        Na, Na_m, Ha, Ha_m = {}, {}, {}, {}
        for c in range(M3):
            Na[c], Na_m[c] = vec(self._dN0m[c])
            j, order = divmod(c, 3)
            if order == 0 and j in dMcs:
                Ha[c], Ha_m[c] = mat(dMcs[j]), mat(dMcs[j], part="dm")
        Hm = direct["Hdm"]
        Fd = {c: Hinv * (Na[c] - Ha[c] * F) if c in Ha else Hinv * Na[c] for c in range(M3)}
        Fd["m"] = direct["dfdm_mat"]
        Ku = K.motors["K_u"]
        J_direct = self._jacobian(Fd)  # the direct form, as :meth:`evaluate` gives it
        for j in range(n):
            Fd[("u", j)] = arb_mat([[Hinv[i, j] * Ku[j]] for i in range(n)])

        def width(b):  # z_b - z^_b as a ball
            if b == "m":
                k = 3 * n
                return _arb_interval(arb, float(lo[k]), float(hi[k])) - arb(float(mid[k]))
            if isinstance(b, tuple):
                j = b[1]
                return _arb_interval(arb, float(u_lo[j]), float(u_hi[j])) - arb(float(umid[j]))
            j, order = divmod(b, 3)
            k = order * n + j
            return _arb_interval(arb, float(lo[k]), float(hi[k])) - arb(float(mid[k]))

        widths = {b: width(b) for b in dims}
        active = [b for b in dims if not widths[b].is_zero()]
        out = [[None] * M3 for _ in range(n)]
        for a in range(M3):
            acc = arb_mat([[centre["J"][i][a]] for i in range(n)])
            for b in active:
                if isinstance(b, tuple):  # F_{a u_j} = -H^-1 H_a F_{u_j}
                    if a not in Ha:
                        continue
                    Fab = -(Hinv * (Ha[a] * Fd[b]))
                elif b == "m":  # F_am = H^-1 (N_am - H_am F - H_a F_m - H_m F_a)
                    rhs = Na_m[a] - Hm * Fd[a]
                    if a in Ha:
                        rhs = rhs - Ha_m[a] * F - Ha[a] * Fd["m"]
                    Fab = Hinv * rhs
                else:
                    key = (min(a, b), max(a, b))
                    Nab, _ = vec(self._d2N0m[key])
                    rhs = Nab
                    ja, oa = divmod(a, 3)
                    jb, ob = divmod(b, 3)
                    if oa == 0 and ob == 0 and (min(ja, jb), max(ja, jb)) in self.d2M:
                        rhs = rhs - mat(self.d2M[(min(ja, jb), max(ja, jb))]) * F
                    if a in Ha:
                        rhs = rhs - Ha[a] * Fd[b]
                    if b in Ha:
                        rhs = rhs - Ha[b] * Fd[a]
                    Fab = Hinv * rhs
                acc = acc + Fab * widths[b]
            for i in range(n):
                lo_c, hi_c = _lo_hi(acc[i, 0])
                lo_d, hi_d = _lo_hi(J_direct[i][a])
                lo_, hi_ = max(lo_c, lo_d), min(hi_c, hi_d)
                out[i][a] = _arb_interval(arb, lo_, hi_) if lo_ <= hi_ else J_direct[i][a]
        return out

    def payload_parts(self, x_lo, x_hi, u):
        """``(H0, H1, Na, Nb, qdd)`` with ``H = H0 + m H1`` and ``N = Na + m Nb`` enclosed over the state box
        ``[x_lo, x_hi]`` (3N, kernel layout) at the input ``u`` (arb matrices N x N and N x 1; ``qdd`` the
        acceleration balls): the polynomials are evaluated once, the payload is left symbolic."""
        fl = _flint()
        arb, arb_mat = fl.arb, fl.arb_mat
        K = self.kernel
        n = self.n
        gens, _ = K._gens(np.r_[np.asarray(x_lo, float), 0.0], np.r_[np.asarray(x_hi, float), 0.0])
        cache: dict = {}
        H0, H1 = K.pair_mats(K.polys["Mcs"], gens, cache)
        for i in range(n):
            H0[i, i] += K.motors["J_r"][i]
        A0, Nb = K.pair_mats(self._N0m, gens, cache)
        Na = arb_mat([[A0[i, 0] + K.motors["K_u"][i] * arb(float(u[i]))] for i in range(n)])
        return H0, H1, Na, Nb, gens[3 * n:]

    def f_over_payload(self, x_lo, x_hi, u, m_lo: float, m_hi: float, pieces: int = 8) -> list | None:
        """Enclosures of ``f(x, u, m)`` for x in ``[x_lo, x_hi]`` (3N, kernel layout; a point or a small box),
        a fixed input ``u`` and every payload in ``[m_lo, m_hi]``.

        ``H`` and ``N`` are affine in ``m`` (:meth:`payload_parts`, the polynomials evaluated once), so on each
        of ``pieces`` equal pieces of the range, about its middle ``mc``::

            F(m) = F(mc) + F'(mc) (m - mc) + F''(xi) (m - mc)^2 / 2,
            F' = H^-1 (Nb - H1 F),   F''/2 = -H^-1 H1 F',

        with the first two terms at ``mc`` (tight: the cancellation between the feed-forward and the
        dynamics at a payload is kept) and ``F''`` enclosed over the piece; intersected with the direct
        enclosure ``H(piece)^-1 N(piece)``; ``f = -r qdd + F``, the hull over the pieces. Returns N arb balls,
        or None if ``H`` is not provably invertible."""
        arb = _flint().arb
        H0, H1, Na, Nb, qdd = self.payload_parts(x_lo, x_hi, u)
        edges = np.linspace(m_lo, m_hi, pieces + 1) if m_hi > m_lo else np.array([m_lo, m_hi])
        hull = [None] * self.n
        for pa, pb in zip(edges[:-1], edges[1:]):
            mc = 0.5 * (pa + pb)
            Mp = _arb_interval(arb, float(pa), float(pb))
            try:
                Hc_inv = (H0 + H1 * arb(mc)).inv()
                HM_inv = (H0 + H1 * Mp).inv()
            except ZeroDivisionError:
                return None
            Fc = Hc_inv * (Na + Nb * arb(mc))
            dFc = Hc_inv * (Nb - H1 * Fc)
            FM = HM_inv * (Na + Nb * Mp)
            dFM = HM_inv * (Nb - H1 * FM)
            second = HM_inv * (H1 * dFM)
            dM = Mp - arb(mc)
            h = max(abs(float(dM.lower())), abs(float(dM.upper())))
            dM2 = _arb_interval(arb, 0.0, float(np.nextafter(h * h, np.inf)))
            for i in range(self.n):
                t2 = Fc[i, 0] + dFc[i, 0] * dM - second[i, 0] * dM2
                lo2, hi2 = _lo_hi(t2)
                lo1, hi1 = _lo_hi(FM[i, 0])
                lo, hi = max(lo1, lo2), min(hi1, hi2)
                piece = _arb_interval(arb, lo, hi) if lo <= hi else FM[i, 0]
                hull[i] = piece if hull[i] is None else hull[i].union(piece)
        r = self.kernel.motors["r"]
        return [-r * qdd[i] + hull[i] for i in range(self.n)]


def jerk_interval(kernel: IntervalKernel) -> JerkInterval:
    """The :class:`JerkInterval` of a model's interval kernel (:func:`~manipctl.decomposition.interval.
    interval_kernel`): ``N0`` and its 3N derivatives as exact polynomials."""
    n = kernel.n
    P = kernel.polys
    N0 = []
    for i in range(n):
        p: dict = _pscale(P["RLG"][0][i][0], _flint().arb(-1))
        for j in range(n):
            p = _padd(p, _pshift(_recombine(P["X1"], n, i, j), 2 * n + j), scale=_flint().arb(-1))
            p = _padd(p, _pshift(_recombine(P["X2p"], n, i, j), 3 * n + j), scale=_flint().arb(-1))
        N0.append(p)
    dN0 = [[_deriv(N0[i], c, n) for c in range(3 * n)] for i in range(n)]
    d2N0 = [{(a, b): _deriv(dN0[i][a], b, n) for a in range(3 * n) for b in range(a, 3 * n)} for i in range(n)]
    dM = P["dMcs"]
    d2M = {(a, b): PolyMatrix([[_pdq(dM[a][i][j], b, n) for j in range(n)] for i in range(n)])
           for a in dM for b in dM if b >= a}
    return JerkInterval(kernel=kernel, N0=N0, dN0=dN0, d2N0=d2N0, d2M=d2M)

