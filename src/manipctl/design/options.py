"""Design options: every choice of methods §4-§7, §12 (§12.1, §12.4, §12.7, §12.8, §12.9, §12.17) and §13.3, validated."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

from manipctl.design.feedforward import FEEDFORWARD_MODELS
from manipctl.errors import ConfigError

#: Default closed-loop poles of a subsystem (1/s): two poles near the natural
#: electromechanical ones, dominant pole at -20 (methods §4.1). Kept here, not in
#: :mod:`manipctl.design.linear`, so that the option parsers of the command line do not import scipy.
DEFAULT_POLES: tuple[float, float, float] = (-20.0, -150.0, -250.0)

__all__ = ["DesignOptions", "CONTROLLERS", "THESIS_EPS", "THESIS_EPS_SETS", "default_eps"]

CONTROLLERS = ("linear", "pd", "local", "global", "centralized", "hier1", "hier2", "matched-linear", "pd-gravity",
               "computed-torque")
#: The thesis's boundary-layer sets (methods §0.2, §9.2); the first is the default of Ch. 4.
THESIS_EPS = (0.25, 0.2, 0.54)
THESIS_EPS_SETS = ((0.25, 0.2, 0.54), (0.2, 0.15, 0.5), (0.6, 0.3, 0.7), (0.4, 0.15, 0.5), (0.4, 0.3, 0.5))


def default_eps(n: int) -> tuple[float, ...]:
    """The thesis's first eps set for a 3-joint arm; 0.25 per joint otherwise."""
    return THESIS_EPS if n == 3 else tuple([0.25] * n)


def _tuple(v, name: str, n: int | None = None, positive: bool = False) -> tuple[float, ...] | None:
    if v is None:
        return None
    if isinstance(v, (int, float)):
        vals = (float(v),)
    else:
        try:
            vals = tuple(float(x) for x in v)
        except (TypeError, ValueError):
            raise ConfigError(f"{name}: expected numbers (got {v!r})") from None
    if not vals or not all(math.isfinite(x) for x in vals):
        raise ConfigError(f"{name}: expected finite numbers (got {v!r})")
    if positive and any(x <= 0 for x in vals):
        raise ConfigError(f"{name}: every value must be > 0 (got {list(vals)})")
    if n is not None and len(vals) not in (1, n):
        raise ConfigError(f"{name}: expected 1 or {n} values (got {len(vals)})")
    return vals


@dataclass(frozen=True)
class DesignOptions:
    """All options of a controller design (frozen). Defaults are the faithful thesis reading.

    Parameters
    ----------
    controller : {'linear', 'pd', 'local', 'global', 'centralized', 'hier1', 'hier2', 'matched-linear', 'pd-gravity', 'computed-torque'}
    bounds : {'element', 'ratio'}
        Bounding mode of the decomposition (methods §12.5).
    poles : 3 floats
        Closed-loop poles of each nominal decoupled subsystem (methods §4.1 rule: two near the natural
        electromechanical ones, the dominant one at -15..-30).
    linear_method : {'poles', 'lqr'}
        How ``linear`` computes K_i (pole placement, or LQR with Bryson weights ``lqr_weights``).
    lqr_weights : 4 floats
        (q_position, q_velocity, q_acceleration, r_voltage) of the per-joint LQR.
    eps : N floats or None
        Boundary layers eps_i (None: the thesis set (0.25, 0.2, 0.54) for N = 3).
    q_scale : float or N floats
        Q_i = q_i I_3 in the (scaled) error coordinates.
    error_scaling : float or None
        omega_c of methods §12.9: xi_i = S x~_i, S = diag(1, 1/omega_c, 1/omega_c^2). Default 20 rad/s, the
        choice of methods §12.9 (Q_i = q I_3 as the thesis did, but in scaled error coordinates);
        None or 1.0: unscaled (Q_i = q I_3 in original units, which weights position error negligibly).
    beta : N floats or None
        Weights beta_i of the composite Lyapunov function (None: all 1, methods §12.17).
    boundary_layer : {'constant', 'sampled'}
        'sampled': eps_i(t) = rho_i^2 / g_i with g_i = 1/(T (P_i B_i)_3 b_i,max) (methods §13.3).
    feedforward : bool
        Apply a feed-forward voltage (below).
    feedforward_model : {'joint', 'inverse-dynamics'}
        'joint': each joint's nominal feed-forward (qddd_d - abar . x_d)/bbar (methods §4); 'inverse-dynamics':
        the nominal full model's inverse at the middle of the decomposition's payload range
        (:mod:`manipctl.design.feedforward`; needs the model: ``design(..., model=...)``).
    control_period_s : float
        Sample period T of the digital controller (used by the sampled boundary layer).
    layer_period_s : float or None
        The period the sampling-aware boundary layer's gain g_i = 1/(T_layer (P_i B_i)_3 b_i,max) is designed
        for (None: ``control_period_s``, the gain at the sampling limit). A longer one lowers the gain inside
        the layer by T / T_layer; the LMI certificate of the digital controller covers such a layer where it
        cannot cover the one at the sampling limit (docs/certificates.md §8).
    coordinator_period_s : float or None
        T_c of the hierarchical coordinator (None: 0.01 s).
    input_coupling : {'bound', 'neglect'}
        Methods §12.1: (b) bound the input coupling b_ij (default) or (a) neglect it in the design.
    surface : {'cl81', 'leitmann81'}
        Methods §12.4: mu = rho B^T P x~ (Corless-Leitmann 1981) or mu = B^T P x~ (Leitmann 1981).
    coordinator_scaled : bool
        Methods §12.7: the Method-2 coordinator divides rho_U2 by (1 - delta_bar).
    coordinator_sends : {'correction', 'rho'}
        Methods §12.8: the Method-1 coordinator sends the whole held correction, or only rho_U1.
    lyapunov_q : 3 floats or None
        Non-uniform diagonal shape of Q_i (times q_i); None: identity.
    central_nominal : {'minimax', 'midpoint'}
        Nominal input matrix of the centralized law: the element midpoints (methods §6), or the matrix
        minimising the worst relative input-gain error kappa over the sampled region (methods §13.4).
    """

    controller: str
    bounds: str = "element"
    poles: tuple[float, ...] = DEFAULT_POLES
    linear_method: str = "poles"
    lqr_weights: tuple[float, ...] = (1e4, 1e2, 1.0, 1e-2)
    eps: tuple[float, ...] | None = None
    q_scale: tuple[float, ...] = (1.0,)
    error_scaling: float | None = 20.0
    beta: tuple[float, ...] | None = None
    boundary_layer: str = "constant"
    feedforward: bool = False
    feedforward_model: str = "joint"
    control_period_s: float = 1e-3
    layer_period_s: float | None = None
    coordinator_period_s: float | None = None
    input_coupling: str = "bound"
    surface: str = "cl81"
    coordinator_scaled: bool = False
    coordinator_sends: str = "correction"
    lyapunov_q: tuple[float, ...] | None = None
    central_nominal: str = "minimax"

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        choices = {
            "controller": CONTROLLERS, "bounds": ("element", "ratio"), "linear_method": ("poles", "lqr"),
            "boundary_layer": ("constant", "sampled"), "input_coupling": ("bound", "neglect"),
            "surface": ("cl81", "leitmann81"), "coordinator_sends": ("correction", "rho"),
            "central_nominal": ("minimax", "midpoint"), "feedforward_model": FEEDFORWARD_MODELS,
        }
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise ConfigError(f"{name}: must be one of {', '.join(allowed)} (got {getattr(self, name)!r})")
        poles = _tuple(self.poles, "poles")
        if len(poles) != 3:
            raise ConfigError(f"poles: a third-order subsystem needs 3 poles (got {len(poles)})")
        if any(p >= 0 for p in poles):
            raise ConfigError(f"poles: every pole must be negative (got {list(poles)})")
        set_("poles", poles)
        lw = _tuple(self.lqr_weights, "lqr_weights", positive=True)
        if len(lw) != 4:
            raise ConfigError(f"lqr_weights: expected 4 values (got {len(lw)})")
        set_("lqr_weights", lw)
        set_("eps", _tuple(self.eps, "eps", positive=True))
        set_("q_scale", _tuple(self.q_scale, "q_scale", positive=True))
        set_("beta", _tuple(self.beta, "beta", positive=True))
        set_("lyapunov_q", _tuple(self.lyapunov_q, "lyapunov_q", positive=True))
        if self.lyapunov_q is not None and len(self.lyapunov_q) != 3:
            raise ConfigError(f"lyapunov_q: expected 3 values (got {len(self.lyapunov_q)})")
        if self.error_scaling is not None:
            w = float(self.error_scaling)
            if not math.isfinite(w) or w <= 0:
                raise ConfigError(f"error_scaling: omega_c must be > 0 (got {self.error_scaling})")
            set_("error_scaling", w)
        T = float(self.control_period_s)
        if not math.isfinite(T) or T <= 0:
            raise ConfigError(f"control_period_s: must be > 0 (got {self.control_period_s})")
        set_("control_period_s", T)
        if self.layer_period_s is not None:
            TL = float(self.layer_period_s)
            if not math.isfinite(TL) or TL < T:
                raise ConfigError(f"layer_period_s: must be finite and >= the control period {T:g} s (a shorter "
                                  f"one puts the layer's gain past the sampling limit; got {self.layer_period_s})")
            if self.boundary_layer != "sampled":
                raise ConfigError("layer_period_s: sets the sampling-aware layer's gain; it needs "
                                  "boundary_layer='sampled'")
            set_("layer_period_s", TL)
        if self.coordinator_period_s is not None:
            Tc = float(self.coordinator_period_s)
            if not math.isfinite(Tc) or Tc <= 0:
                raise ConfigError(f"coordinator_period_s: must be > 0 (got {self.coordinator_period_s})")
            set_("coordinator_period_s", Tc)
        set_("feedforward", bool(self.feedforward))
        if self.feedforward_model != "joint" and not self.feedforward:
            raise ConfigError(f"feedforward_model: {self.feedforward_model!r} needs feedforward=True")
        set_("coordinator_scaled", bool(self.coordinator_scaled))

    # per-joint expansions -----------------------------------------------------------------------
    def eps_for(self, n: int) -> tuple[float, ...]:
        e = default_eps(n) if self.eps is None else self.eps
        return _expand(e, n, "eps")

    def q_for(self, n: int) -> tuple[float, ...]:
        return _expand(self.q_scale, n, "q_scale")

    def beta_for(self, n: int) -> tuple[float, ...]:
        return _expand((1.0,) if self.beta is None else self.beta, n, "beta")

    @property
    def is_hierarchical(self) -> bool:
        return self.controller in ("hier1", "hier2")

    @property
    def coordinator_period(self) -> float | None:
        if not self.is_hierarchical:
            return None
        return 0.01 if self.coordinator_period_s is None else self.coordinator_period_s

    def with_changes(self, **kw) -> "DesignOptions":
        return replace(self, **kw)

    def to_dict(self) -> dict:
        d = asdict(self)
        if d["feedforward_model"] == "joint":
            del d["feedforward_model"]  # the default is left out: designs from before the option keep their hash
        if d["layer_period_s"] is None:
            del d["layer_period_s"]  # likewise
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}


def _expand(vals: tuple[float, ...], n: int, name: str) -> tuple[float, ...]:
    if len(vals) == 1:
        return tuple(vals) * n
    if len(vals) != n:
        raise ConfigError(f"{name}: expected 1 or {n} values, one per joint (got {len(vals)})")
    return tuple(vals)
