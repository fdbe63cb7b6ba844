"""The paper's 2-D handle spring: the force the user feels and the force they apply.

The handle moves in the horizontal plane; a spring of k = 500 N/m pulls it to
the origin, so the user's push is measured as k times the displacement. A
stiff spring on z holds the handle to the plane. Forces are saturated at the
device's limit (12 N on the Omega.7): at 500 N/m that is reached at 2.4 cm.
"""

from dataclasses import dataclass

import numpy as np

from guide_common import paper
from guide_drivers.omega7.device import MAX_FORCE_N, render_spring


@dataclass(frozen=True)
class Spring2D:
    k_npm: float = paper.SPRING_K_NPM
    """Planar stiffness toward the origin, N/m."""
    k_z_npm: float = 2000.0
    """Stiffness holding the handle to the horizontal plane, N/m."""
    damping_nspm: float = 5.0
    """Viscous damping of the rendered force, N*s/m (keeps the 1 kHz loop stable)."""
    max_force_n: float = MAX_FORCE_N

    def rendered_force(self, position_m, velocity_mps=(0.0, 0.0, 0.0)):
        """Force (x, y, z) the device renders on the handle, N; and whether it saturated.

        Non-finite inputs render no force (and count as saturated). The law is
        device.render_spring, which the simulated handle's compiled loop runs too.
        """
        force = np.zeros(3)
        saturated = render_spring(np.asarray(position_m, dtype=float),
                                  np.asarray(velocity_mps, dtype=float), self.stiffness_npm,
                                  float(self.damping_nspm), float(self.max_force_n), force)
        return force, bool(saturated)

    @property
    def stiffness_npm(self) -> np.ndarray:
        """Stiffness per axis (x, y, z), N/m."""
        return np.array([self.k_npm, self.k_npm, self.k_z_npm], dtype=float)

    def user_force(self, position_m):
        """Return the user's push (x, y) as the spring measures it: k * displacement, N."""
        p = np.asarray(position_m, dtype=float)
        return self.k_npm * p[:2]
