"""How the adaptive DSMC law is evaluated: :class:`DSMCOptions`, frozen and validated.

:class:`~ftc_pin.control.dsmc.AdaptiveDSMC` takes them at construction and keeps
them for its life; :mod:`ftc_pin.control.law` reads them as codes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ..exceptions import GainError
from .law import DEAD_ZONES

__all__ = ["DSMCOptions", "DeadZoneNorm", "Law"]

DeadZoneNorm = Literal["inf", "1", "all"]
Law = Literal["paper", "per_joint"]
_LAWS = ("paper", "per_joint")
_DEFAULT_LAYER_SCALE = 2.0


@dataclass(frozen=True)
class DSMCOptions:
    """How the law is evaluated; frozen, validated, fixed for a controller's life.

    Attributes:
        law: ``"paper"``: the paper's scalar law. ``"per_joint"``: the
            generalisation of ``docs/per_joint_law.md``, with one delta_i,
            K_hat_i and xi_hat_i per joint (delta_i = |w_i| + K_hat_i + eps,
            K_hat_i' = mu |J_i|, xi_hat_i' = beta delta_i |J_i|, each with its
            own dead zone |J_i| >= lambda).
        boundary_layer: ``None`` (the paper: sgn(J)), a width phi > 0 [rad/s]
            to use sat(J / phi) in place of sgn(J), or ``"auto"``: a per-joint
            width sized to the control period, phi_i = layer_scale dt
            (H^-1)_ii (gamma_i + K_hat_i), so that one period of switching
            cannot carry J_i across the layer.
        layer_scale: the factor c of the ``"auto"`` layer (another layer refuses a
            value other than the default 2); it must exceed
            :func:`~ftc_pin.control.workspace.layer_scale_bound` (checked when the
            controller is built), and more than 0.5 always.
        clip_to_effort: clip the torque to the URDF effort limits. With
            ``law="per_joint"`` a joint's estimates also stop adapting while its
            torque is clipped (anti-windup).
        dead_zone: how the paper's law reads "|J_i| >= lambda" in (39)-(40):
            ``"inf"`` max_i |J_i|, ``"1"`` sum_i |J_i|, ``"all"`` min_i |J_i|.
        adapt: ``False`` holds K_hat and xi_hat at K0 and xi0 (:class:`FixedDSMC`).
        leakage: sigma-modification rate sigma [1/s] (0: none, the paper): the
            estimates leak back towards K0 and xi0, which bounds them when noise
            keeps |J| above the dead zone (:mod:`ftc_pin.control.law`).
        K_max: projection bound of K_hat [N m] (inf: none).
        xi_max: projection bound of xi_hat, e.g. 1 / e_min for the smallest
            effectiveness the arm must survive (inf: none).
    """

    law: Law = "paper"
    boundary_layer: float | Literal["auto"] | None = None
    layer_scale: float = _DEFAULT_LAYER_SCALE
    clip_to_effort: bool = False
    dead_zone: DeadZoneNorm = "inf"
    adapt: bool = True
    leakage: float = 0.0
    K_max: float = math.inf
    xi_max: float = math.inf

    def __post_init__(self) -> None:
        if not isinstance(self.law, str) or self.law not in _LAWS:
            raise GainError("law", self.law, f"one of {_LAWS}")
        layer = self.boundary_layer
        if layer is not None and not (isinstance(layer, str) and layer == "auto"):
            try:
                phi = float(layer)
            except (TypeError, ValueError):
                phi = math.nan
            if not math.isfinite(phi) or phi <= 0.0:
                raise GainError("boundary_layer", layer, "None, 'auto' or a width > 0 rad/s")
            object.__setattr__(self, "boundary_layer", phi)
        try:
            scale = float(self.layer_scale)
        except (TypeError, ValueError):
            scale = math.nan
        if not (math.isfinite(scale) and scale > 0.5):
            raise GainError("layer_scale", self.layer_scale, "a number > 0.5")
        object.__setattr__(self, "layer_scale", scale)
        if scale != _DEFAULT_LAYER_SCALE and layer != "auto":
            raise GainError(
                "layer_scale",
                self.layer_scale,
                f"the default {_DEFAULT_LAYER_SCALE:g} with boundary_layer={layer!r}: the "
                "factor c sizes only the 'auto' layer; give boundary_layer='auto' to use it",
            )
        if not isinstance(self.dead_zone, str) or self.dead_zone not in DEAD_ZONES:
            raise GainError("dead_zone", self.dead_zone, f"one of {DEAD_ZONES}")
        for name in ("clip_to_effort", "adapt"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise GainError(name, getattr(self, name), "True or False")
            object.__setattr__(self, name, bool(getattr(self, name)))
        for name, low in (("leakage", 0.0), ("K_max", 0.0), ("xi_max", 1.0)):
            try:
                x = float(getattr(self, name))
            except (TypeError, ValueError):
                x = math.nan
            if math.isnan(x) or x < low or (name == "leakage" and not math.isfinite(x)):
                raise GainError(name, getattr(self, name), f"a number >= {low:g}")
            object.__setattr__(self, name, x)

    @property
    def switch(self) -> str:
        """``"sgn"``, ``"fixed"`` or ``"auto"``: the switching function's code in the law."""
        if self.boundary_layer is None:
            return "sgn"
        return "auto" if self.boundary_layer == "auto" else "fixed"
