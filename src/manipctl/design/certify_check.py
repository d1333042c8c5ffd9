"""Independent re-verification of a saved certificate (``manipctl check-certificate``), without the SDP
solver.

For an ``lmi`` certificate it checks, from the saved numbers only:

* the saved enclosure is the one the certificate was computed on (content hash);
* every matrix inequality at every box and vertex, with a stated margin, the contraction and the eta
  arithmetic, and that the certified ball lies inside the region (:func:`manipctl.design.lmi_check.
  check_lmi_certificate`, numpy eigenvalues and interval arithmetic only);
* the summary (``holds``, ``eta``, ``decay_rate``, ``u_bound``) says no more than the verified detail.

For a ``thesis`` certificate it recomputes the smallest eigenvalue of the saved test matrix.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["check_saved_certificate"]

#: relative slack allowed between the summary and the verified detail (JSON round trip is exact; this only
#: absorbs the summary's own float formatting, none today)
SUMMARY_RTOL = 1e-12


def _arr(v):
    return None if v is None else np.asarray([np.nan if x is None else x for x in v], float)


def _not_more_optimistic(problems, name, summary, verified, larger_is_better: bool) -> None:
    s, v = _arr(summary), _arr(verified)
    if s is None or v is None:
        if (s is None) != (v is None):
            problems.append(f"{name}: summary and detail disagree (one is missing)")
        return
    if s.shape != v.shape:
        problems.append(f"{name}: summary has shape {s.shape}, detail {v.shape}")
        return
    slack = SUMMARY_RTOL * np.maximum(np.abs(v), 1e-300)
    bad = (s > v + slack) if larger_is_better else (s < v - slack)
    bad |= ~np.isfinite(s)
    if np.any(bad):
        k = int(np.argmax(bad))
        problems.append(f"{name}[{k}]: summary {s[k]:.6g} is more optimistic than the verified {v[k]:.6g}")


def check_saved_certificate(saved: dict, design=None) -> tuple[bool, list[str], float]:
    """Re-verify the certificate dict written by ``manipctl certify --out`` (``design``: the certified
    :class:`~manipctl.design.types.ControllerDesign` saved beside it, whose gains must be the certificate's).

    Returns
    -------
    ok : bool
        True when everything the file claims is verified (a file that claims ``holds: false`` is "ok" only
        in the sense that nothing it claims is false; ``ok`` is False for it so that exit code 1 follows).
    problems : list of str
        One line per failed check.
    min_margin : float
        Smallest margin of the matrix inequalities (nan when not applicable).
    """
    problems: list[str] = []
    kind = saved.get("certificate")
    if kind == "lmi":
        from manipctl.decomposition.enclosure import Enclosure
        from manipctl.design.lmi_check import check_lmi_certificate

        detail, enc_d = saved.get("detail"), saved.get("enclosure")
        if not isinstance(detail, dict) or not isinstance(enc_d, dict):
            return False, ["the file has no certificate detail or no enclosure"], math.nan
        try:
            if enc_d.get("form") == "tube":
                from manipctl.design.tube import TubeEnclosure

                enc = TubeEnclosure.from_dict(enc_d)
            else:
                enc = Enclosure.from_dict(enc_d)
        except (KeyError, TypeError, ValueError) as exc:
            return False, [f"enclosure: unreadable ({exc})"], math.nan
        want = detail.get("enclosure_hash")
        if want is not None and want != enc.content_hash():
            problems.append("enclosure: its content hash differs from the one the certificate was computed on")
        ok, probs, margin = check_lmi_certificate(detail, enc, design)
        problems += probs
        if saved.get("holds") and not detail.get("holds"):
            problems.append("holds: the summary says true, the detail false")
        if saved.get("bounds_rigorous") and not enc.rigorous:
            problems.append("bounds_rigorous: true, but the saved enclosure is not rigorous")
        _not_more_optimistic(problems, "eta", saved.get("eta"), detail.get("eta"), larger_is_better=False)
        _not_more_optimistic(problems, "eta_velocity", saved.get("eta_velocity"), detail.get("eta_velocity"), False)
        _not_more_optimistic(problems, "eta_acceleration", saved.get("eta_acceleration"),
                             detail.get("eta_acceleration"), False)
        _not_more_optimistic(problems, "u_bound", saved.get("u_bound"), detail.get("u_bound"), False)
        if saved.get("decay_rate") is not None and detail.get("decay_rate") is not None:
            _not_more_optimistic(problems, "decay_rate", [saved["decay_rate"]], [detail["decay_rate"]], True)
        if not saved.get("holds"):
            problems.append("the certificate does not hold (as the file says)")
        return (ok and not problems), problems, margin
    if kind == "thesis":
        detail = saved.get("detail") or {}
        W = detail.get("test_matrix")
        if W is None:
            return False, ["thesis certificate without a test matrix"], math.nan
        W = np.asarray(W, float)
        if W.ndim != 2 or W.shape[0] != W.shape[1] or not np.all(np.isfinite(W)):
            return False, ["test matrix: not a finite square matrix"], math.nan
        lam = float(np.linalg.eigvalsh(0.5 * (W + W.T)).min())
        if saved.get("holds") and lam <= 0:
            problems.append(f"test matrix: lambda_min = {lam:.6g} <= 0, but the file says the certificate holds")
        stated = detail.get("test_matrix_min_eig")
        if stated is not None and abs(stated - lam) > 1e-9 * max(1.0, abs(lam)):
            problems.append(f"test_matrix_min_eig: stated {stated:.6g}, recomputed {lam:.6g}")
        if not saved.get("holds"):
            problems.append("the certificate does not hold (as the file says)")
        return not problems, problems, lam
    return False, [f"certificate: unknown kind {kind!r}"], math.nan
