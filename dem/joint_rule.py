"""Settings of the joint rule: contacts that form across a joint become smooth joints.

In the shear-box genesis of Bahaaddini et al. (2013) the balls of the two blocks
carry different ``block`` ids, and every contact between balls of different
blocks is a smooth joint whose frame is that of the joint-profile segment under
its contact point. :meth:`dem.simulation.Simulation.apply_joint_rule` installs
such joints on the pairs that touch now; with :attr:`JointRule.enabled` the
step kernel does the same for every contact that forms during the run
(:func:`dem.forces.form_joint_contact`). The settings are saved with the state.

References
----------
Bahaaddini, M., Sharrock, G. & Hebblewhite, B.K. (2013). Numerical direct shear
tests to model the shear behaviour of rock joints. Computers and Geotechnics
51:101-115.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .errors import DEMInputError

#: names these settings had as fields of :class:`dem.state.Parameters` (files saved before
#: the split carry them there; :meth:`JointRule.split_parameters` reads them)
PARAMETER_NAMES = {"joint_rule": "enabled", "joint_profile": "profile", "upper_block": "upper_block",
                   "sj_kn": "kn", "sj_ks": "ks", "sj_radius_multiplier": "radius_multiplier",
                   "sj_friction": "friction", "sj_tan_dilation": "tan_dilation", "sj_tensile": "tensile",
                   "sj_cohesion": "cohesion", "sj_tan_bond_friction": "tan_bond_friction", "sj_bonded": "bonded"}


@dataclasses.dataclass
class JointRule:
    """Joint rule settings (SI).

    Attributes
    ----------
    enabled : bool
        The step kernel turns every new contact between balls of different
        ``block`` ids into a smooth joint.
    profile : (m, 2) array
        Joint polyline ``(x, y)`` (m), x strictly increasing; the frame of a joint
        is that of the segment under its contact point (end segments extended).
    upper_block : int
        Block id of surface 2 (the side the joint normal points into).
    kn, ks : float
        Smooth-joint stiffness per unit area (Pa/m).
    radius_multiplier : float
        ``λ`` of the joint area ``2 λ min(R_A, R_B) t``.
    friction, tan_dilation : float
        Friction coefficient and ``tan ψ`` of the unbonded joint.
    tensile, cohesion : float
        Strengths of a bonded joint (Pa).
    tan_bond_friction : float
        ``tan φ_b`` of the bonded shear strength.
    bonded : bool
        New joints start bonded.
    """

    enabled: bool = False
    profile: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 2)))
    upper_block: int = 1
    kn: float = 0.0
    ks: float = 0.0
    radius_multiplier: float = 1.0
    friction: float = 0.0
    tan_dilation: float = 0.0
    tensile: float = 0.0
    cohesion: float = 0.0
    tan_bond_friction: float = 0.0
    bonded: bool = False

    def check(self) -> None:
        """Raise :class:`dem.errors.DEMInputError` unless the profile is an (m >= 2, 2) polyline
        with strictly increasing x."""
        prof = np.asarray(self.profile, dtype=float)
        if prof.ndim != 2 or prof.shape[0] < 2 or prof.shape[1] != 2 or np.any(np.diff(prof[:, 0]) <= 0):
            raise DEMInputError("joint_profile: expected (m >= 2, 2) polyline with strictly increasing x, "
                                f"found shape {prof.shape}")

    def to_json_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["profile"] = np.asarray(self.profile, dtype=float).tolist()
        return out

    @classmethod
    def from_json_dict(cls, data: dict) -> "JointRule":
        data = dict(data)
        data["profile"] = np.asarray(data["profile"], dtype=float).reshape(-1, 2)
        return cls(**data)

    @classmethod
    def split_parameters(cls, data: dict) -> tuple["JointRule", dict]:
        """The joint rule held in a dict of parameters under their former names
        (:data:`PARAMETER_NAMES`), and the dict without them."""
        rest = dict(data)
        values = {PARAMETER_NAMES[name]: rest.pop(name) for name in list(rest) if name in PARAMETER_NAMES}
        if "profile" in values:
            values["profile"] = np.asarray(values["profile"], dtype=float).reshape(-1, 2)
        return cls(**values), rest
