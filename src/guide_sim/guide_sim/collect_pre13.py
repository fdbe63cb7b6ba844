"""The offline collection path as it was before issue 13, to compare the product's with.

PRE13 is a collect.SessionModels of the pre-#13 pieces (guide_drivers.reference_pre13):
the handle stepped by the old Python spring loop, the old depth renderer, and the old
PNG settings (libpng's adaptive row filter, zlib's default strategy). Give it to
collect_session(models=PRE13) to record a session the old way on the same seeds; no
node uses it (test_collect_equivalence and bench/bench_collect.py do).
"""

from guide_common.depth_codec import PNG_LEVEL, encode_png
from guide_drivers.omega7.spring import Spring2D
from guide_drivers.reference_pre13 import (
    OldBody,
    OldSimulatedOmega7,
    old_handle_advance,
    old_render_depth,
)
from guide_sim.collect import SessionModels
from guide_sim.world import SimClock


class OldHandleSim:
    """The pre-#13 world handle: the old simulated device, stepped by the old Python loop."""

    def __init__(self, spring=None, haptic_dt_s: float = 0.002):
        self.clock = SimClock()
        self.spring = spring or Spring2D()
        self.haptic_dt_s = haptic_dt_s
        self.reset()

    def advance(self, duration_s, hand_force_n):
        old_handle_advance(self.device, self.clock, self.spring, duration_s, hand_force_n,
                           self.haptic_dt_s)

    def user_force_n(self):
        return self.spring.user_force(self.device.position_m())

    def reset(self):
        self.device = OldSimulatedOmega7(max_force_n=self.spring.max_force_n, clock=self.clock)
        self.device.open()


def old_render_person(person, robot_pose, camera, rng, step):
    """Return the pre-#13 renderer's depth image of the person (collect.render_person's)."""
    dx, dy, dth = robot_pose.relative(person.torso_pose())
    return old_render_depth(dx, dy, dth, cam=camera,
                            body=OldBody(half_width_m=person.traits.torso_half_width_m),
                            hand_side=person.traits.hand_side, rng=rng, step=step)


def old_encode_png(depth_mm, level=PNG_LEVEL):
    """Return encode_png as it was before #13: libpng's adaptive filter, default strategy."""
    return encode_png(depth_mm, level, params=())


PRE13 = SessionModels(handle=OldHandleSim, render=old_render_person, encode=old_encode_png)
"""The pre-#13 handle, renderer and PNG settings, for collect_session(models=PRE13)."""
