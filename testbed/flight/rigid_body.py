"""The rigid aircraft's equations of motion that F3 models (docs/sixdof-estimation.md): the
body rates' dynamics about the CG and what an accelerometer at the CG reads.

Body axes x forward, y right, z down; SI. With J the inertia tensor about the CG,

    J ω̇ = M_ref + r_ref × F + r_T × T e_x − ω × (J ω),       f = (F + T e_x) / m,

for the aerodynamic force F and moment M_ref about the reference point, the reference
point's and the thrust line's positions r_ref, r_T from the CG, and the thrust T along
body x (the engines' thrust axes, aircraft/transport: no toe-in, no incidence). Engine
rotor angular momentum is not modelled (JSBSim's turbine model has none).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def structural_to_body(v: np.ndarray) -> np.ndarray:
    """A structural-frame vector (x aft, y right, z up) in body axes (x fwd, z down)."""
    return np.array([-v[0], v[1], -v[2]], dtype=float)


@dataclass(frozen=True)
class RigidBody:
    """Mass (kg), inertia tensor about the CG (3, 3; kg·m², body axes), and the positions
    from the CG (m, body axes) of the aerodynamic reference point and of the thrust line
    (the engines' mean position)."""

    mass: float
    inertia: np.ndarray
    ref_arm: np.ndarray
    thrust_arm: np.ndarray

    @classmethod
    def from_mass_properties(
        cls, mass: dict[str, float], ref_point: np.ndarray, engines: np.ndarray
    ) -> RigidBody:
        """From a JSBSim model's mass properties (:meth:`~testbed.flight.jsbsim_host.
        JSBSimHost.mass_properties`: kg, m, kg·m²; CG in the structural frame), the
        lattice's reference point and the engines' mean position (structural frame, m)."""
        cg = np.array([mass["cg_x_m"], mass["cg_y_m"], mass["cg_z_m"]])
        ixz = mass["ixz_kgm2"]
        # JSBSim's sign of the product of inertia, measured: J = [[Ixx, 0, +Ixz], …]
        # reproduces its ṗ, ṙ to 1e-8 rad/s² (docs/sixdof-estimation.md)
        inertia = np.array([[mass["ixx_kgm2"], 0.0, ixz], [0.0, mass["iyy_kgm2"], 0.0],
                            [ixz, 0.0, mass["izz_kgm2"]]])  # fmt: skip
        return cls(mass["mass_kg"], inertia, structural_to_body(np.asarray(ref_point) - cg),
                   structural_to_body(np.asarray(engines) - cg))  # fmt: skip

    @property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia)

    def moment_about_cg(
        self, force: np.ndarray, moment_ref: np.ndarray, thrust: float
    ) -> np.ndarray:
        """Aerodynamic + thrust moment about the CG (N·m, body axes)."""
        return moment_ref + cross(self.ref_arm, force) + cross(self.thrust_arm, (thrust, 0.0, 0.0))

    def rate_derivative(
        self, rates: np.ndarray, force: np.ndarray, moment_ref: np.ndarray, thrust: float
    ) -> np.ndarray:
        """ω̇ (rad/s², body axes) of the module docstring."""
        j = self.inertia
        m = self.moment_about_cg(force, moment_ref, thrust) - cross(rates, j @ rates)
        return np.linalg.solve(j, m)


def cross(a, b) -> np.ndarray:
    """a × b of two 3-vectors (numpy's cross costs ~10 µs a call on this path)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def skew(v: np.ndarray) -> np.ndarray:
    """[v]×: the matrix of the cross product v × ·."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
