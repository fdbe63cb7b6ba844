"""A simulated blindfolded participant holding the robot's haptic handle.

The person is a unicycle walker (Arechavaleta et al. 2008) who feels the
handle move through a reaction delay, and steers and paces themselves to keep
their hand at its rest point, with a damped second-order heading response
(the form of Fajen & Warren 2003) and a first-order speed response. Like the
reactive followers of Ranasinghe et al. (2016) they only extrapolate what they
felt, so they lag the robot's turns. The hand sits at a
preferred point in front of the torso, to one side (sighted-guide technique);
the arm (van Beek et al. 2015) and the handle's 500 N/m spring couple it to
the handle, so the force they feel is the series stiffness times the gap.
Stepping makes the torso sway sideways once per stride; heading drifts
slowly (Souman et al. 2009). Every gain, delay and offset is a trait drawn per
person from the ranges in docs/participants.md. The body the depth camera sees
(depth_scene: torso with its sway, head, the arms, the hand on the handle) is
the person's own, from the same traits. No rclpy here.
"""

from collections import deque
from dataclasses import asdict, dataclass
import math

import numpy as np

from guide_collect.random_guidance import participant_id
from guide_common import robot_description, streams
from guide_common.geometry import Pose2D, points_in_frame, wrap_angle, yaw_of_quaternion
from guide_drivers.xtion.depth_render import Body, Scene, figure_scene
from guide_sim import contact

HANDLE_MOUNT_X_M = robot_description.HANDLE_MOUNT_XYZ_M[0]
"""Where the handle's rest point sits on the robot (robot frame x), m."""
ARM_SWING_RAD = math.radians(50.0)
"""How far the arm swings freely from its usual angle toward the handle, rad."""
HAND_SWAY_SHARE = 0.3
"""Share of the torso's sway that reaches the hand (shoulder and elbow absorb the rest)."""


@dataclass(frozen=True)
class Traits:
    """One person's way of following. Ranges and sources: docs/participants.md."""

    participant_id: str
    reaction_delay_s: float
    """Delay between the handle's motion and the response, s (0.2-0.5; ankle and stepping
    responses 0.2-0.3 s, Hof et al. 2010; trunk steering ~0.2 s, Arechavaleta et al. 2008)."""
    speed_tau_s: float
    """Time constant of speed changes, s (0.3-0.6)."""
    position_gain_per_s: float
    """How fast the follower closes a gap to where their hand should be, 1/s (0.8-1.6)."""
    max_speed_mps: float
    """Fastest a blindfolded person walks here, m/s (0.6-1.1; Hallemans 2010: 0.84 +- 0.28)."""
    heading_damping: float
    """b of the heading response, 1/s (3.0-4.5; Fajen & Warren b = 3.25, refit 2.02)."""
    heading_stiffness: float
    """k of the heading response, 1/s^2 (4.9-7.5; Fajen & Warren 7.5, refit 4.91)."""
    side_step_gain_per_s: float
    """Sideways stepping per metre of sideways gap, 1/s (0.1-0.4: people rarely side-step)."""
    trail_m: float
    """How far the hand trails its rest point when walking steadily, m (0.01-0.04: the
    steady pull of 1-4 N that guided walking shows)."""
    reach_m: float
    """Hand ahead of the torso centre, m (0.35-0.55)."""
    lateral_offset_m: float
    """Hand left (+) or right (-) of the torso centre, m; the person walks on the other side
    of the robot's path (|offset| 0-0.25; sighted guide: ~0.2)."""
    arm_stiffness_npm: float
    """Arm in series with the 500 N/m handle spring, N/m (90-180; van Beek: 135)."""
    sway_amplitude_m: float
    """Side-to-side torso sway, m, peak (0.01-0.035)."""
    stride_hz_per_mps: float
    """Stride frequency per unit speed above a 0.25 Hz floor (sway at ~0.4-0.55 Hz at
    0.2-0.4 m/s)."""
    heading_drift_radps: float
    """Random-walk intensity of heading drift, rad/s/sqrt(s) (0.01-0.05; Souman 2009)."""
    speed_noise_mps: float
    """Speed noise, m/s/sqrt(s) (0.005-0.02)."""
    torso_half_width_m: float
    """Half shoulder width, m (0.18-0.25; Pheasant)."""
    hand_side: float
    """+1: holds the handle with the right hand (all of the paper's participants were
    right-handed); -1: the left."""

    def as_dict(self):
        return asdict(self)


def draw_traits(rng: np.random.Generator, participant_id: str) -> Traits:
    """Draw one participant's traits; the same rng state always gives the same person."""
    u = rng.uniform
    side = 1.0 if rng.random() < 0.5 else -1.0
    magnitude = u(0.0, 0.25)
    return Traits(
        participant_id=participant_id,
        reaction_delay_s=u(0.2, 0.5),
        speed_tau_s=u(0.3, 0.6),
        position_gain_per_s=u(0.8, 1.6),
        max_speed_mps=u(0.6, 1.1),
        heading_damping=u(3.0, 4.5),
        heading_stiffness=u(4.9, 7.5),
        side_step_gain_per_s=u(0.1, 0.4),
        trail_m=u(0.03, 0.07),
        reach_m=u(0.35, 0.55),
        lateral_offset_m=side * magnitude,
        arm_stiffness_npm=u(30.0, 60.0),
        sway_amplitude_m=u(0.01, 0.035),
        stride_hz_per_mps=u(0.5, 0.8),
        heading_drift_radps=u(0.01, 0.05),
        speed_noise_mps=u(0.005, 0.02),
        torso_half_width_m=u(0.18, 0.25),
        hand_side=1.0 if rng.random() < 0.9 else -1.0,
    )


NEW_KINDS = ('in_range', 'far_side', 'slow', 'long_delay', 'in_range', 'swaying', 'combined',
             'in_range')
"""The kinds of new people (the adaptation experiment), by index modulo 8: three of eight in
the training ranges, five outside them (docs/participants.md, "New people")."""


def draw_new_person(rng: np.random.Generator, participant_id: str, kind: str) -> Traits:
    """Draw a new person of a kind: the training ranges, then the kind's traits outside them.

    far_side: the hand 0.35-0.45 m to the side (training 0-0.25 m); slow: top speed
    0.35-0.5 m/s and a speed lag of 0.7-0.9 s (0.6-1.1 m/s, 0.3-0.6 s); long_delay: a
    reaction delay of 0.6-0.9 s (0.2-0.5 s); swaying: sway 0.05-0.08 m and heading drift
    0.06-0.1 rad/s (0.01-0.035 m, 0.01-0.05 rad/s); combined: the hand 0.3-0.4 m to the
    side, top speed 0.45-0.55 m/s and a delay of 0.55-0.7 s together.
    """
    base = draw_traits(rng, participant_id)
    u = rng.uniform
    side = 1.0 if rng.random() < 0.5 else -1.0
    changes = {
        'in_range': {},
        'far_side': {'lateral_offset_m': side * u(0.35, 0.45)},
        'slow': {'max_speed_mps': u(0.35, 0.5), 'speed_tau_s': u(0.7, 0.9)},
        'long_delay': {'reaction_delay_s': u(0.6, 0.9)},
        'swaying': {'sway_amplitude_m': u(0.05, 0.08), 'heading_drift_radps': u(0.06, 0.1)},
        'combined': {'lateral_offset_m': side * u(0.3, 0.4), 'max_speed_mps': u(0.45, 0.55),
                     'reaction_delay_s': u(0.55, 0.7)},
    }
    if kind not in changes:
        raise ValueError(f'unknown kind of new person {kind!r}; one of {sorted(changes)}')
    return Traits(**{**base.as_dict(), **changes[kind]})


def participant_traits(seed: int, index: int) -> Traits:
    """Return the index-th participant of a seeded population (P00, P01, ...)."""
    return draw_traits(streams.training(seed, index, streams.Purpose.TRAITS),
                       participant_id(index))


def episode_rng(seed: int, participant_index: int, episode_id: int) -> np.random.Generator:
    """Return the noise source of one participant's episode (the same live and offline)."""
    return streams.training(seed, participant_index, streams.Purpose.GAIT, episode_id)


def depth_body(traits: Traits) -> Body:
    """Return the figure the depth camera sees of this person (shoulders from the traits), m."""
    return Body(half_width_m=traits.torso_half_width_m)


MAX_ODOM_M = 1e6
"""Farthest odom position a person follows, m: no session drives 1000 km on odometry."""


class BadOdometry(ValueError):
    """An odom message the person cannot follow; the message says why."""


def robot_pose(x_m, y_m, orientation) -> Pose2D:
    """Return the robot's pose in one odom message (orientation: x, y, z, w), or raise.

    A non-finite position or quaternion (one of infs still has a finite yaw) is
    refused: the person's pose is built on the robot's at every reset and step, so
    one NaN would make the person, and every force and pose they publish after it,
    NaN for good. So is a position beyond MAX_ODOM_M (at 1.8e308 m the person's
    arithmetic overflowed: the hand force came out NaN).
    """
    pose = Pose2D(float(x_m), float(y_m), yaw_of_quaternion(orientation))
    q = orientation
    if not all(math.isfinite(v) for v in (x_m, y_m, q.x, q.y, q.z, q.w, pose.theta_rad)):
        raise BadOdometry(f'non-finite odom pose (x {x_m}, y {y_m}, orientation '
                          f'{q.x}, {q.y}, {q.z}, {q.w})')
    if max(abs(pose.x_m), abs(pose.y_m)) > MAX_ODOM_M:
        raise BadOdometry(f'odom pose (x {x_m:.3g}, y {y_m:.3g}) beyond {MAX_ODOM_M:g} m')
    return pose


def series_stiffness(arm_npm: float, handle_npm: float) -> float:
    return arm_npm * handle_npm / (arm_npm + handle_npm)


class Participant:
    """One person's body and behaviour, stepped at a fixed dt by the world.

    World frame: the mocap frame (x, y, theta). The robot's pose is given at
    each step; the person answers the handle it carries.
    """

    def __init__(self, traits: Traits, rng: np.random.Generator, dt_s: float = 0.05,
                 handle_k_npm: float = 500.0):
        self.traits = traits
        self.rng = rng
        self.dt_s = dt_s
        self.k_series = series_stiffness(traits.arm_stiffness_npm, handle_k_npm)
        self.body = depth_body(traits)
        self._delay_steps = max(1, int(round(traits.reaction_delay_s / dt_s)))
        self.reset(Pose2D())

    def reset(self, robot: Pose2D):
        """Stand still where the hand reaches the handle, as at the start of an episode."""
        t = self.traits
        mount = robot.compose(HANDLE_MOUNT_X_M, 0.0, 0.0)
        self.pose = mount.compose(-t.reach_m, -t.lateral_offset_m, 0.0)
        self.pose = Pose2D(self.pose.x_m, self.pose.y_m, robot.theta_rad)
        self.v_mps = 0.0
        self.w_radps = 0.0
        self.side_mps = 0.0
        self.phase = float(self.rng.uniform(0, 2 * math.pi))
        self.time_s = 0.0
        mount_xy = np.array([mount.x_m, mount.y_m])
        self._felt = deque([mount_xy] * (self._delay_steps + 1), maxlen=self._delay_steps + 1)
        self.pull_world = np.zeros(2)

    # --- what sensors see ------------------------------------------------------
    def sway_m(self) -> float:
        return self.traits.sway_amplitude_m * math.sin(self.phase)

    def torso_pose(self) -> Pose2D:
        """Torso centre with its sway, and the walking heading (world)."""
        return self.pose.compose(0.0, self.sway_m(), 0.0)

    def depth_scene(self, robot: Pose2D) -> Scene:
        """Return what the robot's backward depth camera sees of this person (robot frame).

        The torso (with its sway) where it stands relative to the robot, the head,
        and the arms: the handle hand at the handle's rest point, the other hanging.
        """
        dx, dy, dth = robot.relative(self.torso_pose())
        return figure_scene(dx, dy, dth, self.body, handle_xy_m=(HANDLE_MOUNT_X_M, 0.0),
                            hand_side=self.traits.hand_side)

    def hand_point(self, mount_xy=None) -> np.ndarray:
        """Where the hand would rest with no pull (world, m).

        The arm swings freely toward the handle up to ARM_SWING_RAD either side of its
        usual angle; only a change of distance, or a swing past that limit, pulls.
        Part of the torso's sway reaches the hand.
        """
        t = self.traits
        shoulder = self.pose.compose(0.0, HAND_SWAY_SHARE * self.sway_m(), 0.0)
        usual = math.atan2(t.lateral_offset_m, t.reach_m)
        angle = usual
        if mount_xy is not None:
            bearing = math.atan2(mount_xy[1] - shoulder.y_m, mount_xy[0] - shoulder.x_m)
            swing = wrap_angle(bearing - self.pose.theta_rad - usual)
            angle = usual + min(max(swing, -ARM_SWING_RAD), ARM_SWING_RAD)
        length = math.hypot(t.reach_m, t.lateral_offset_m)
        heading = self.pose.theta_rad + angle
        return np.array([shoulder.x_m + length * math.cos(heading),
                         shoulder.y_m + length * math.sin(heading)])

    def keep_out(self, robot: Pose2D, radius_m: float) -> bool:
        """Stop the torso where it touches the robot's disc (radius_m); True on contact.

        A person who walks into the robot, or whom it backs into, is stopped against
        its body: moved back to touching, their walking speed zero (contact.push_out).
        """
        torso = self.torso_pose()
        dx, dy = contact.push_out((robot.x_m, robot.y_m), (torso.x_m, torso.y_m),
                                  torso.theta_rad, self.body.half_depth_m,
                                  self.body.half_width_m, radius_m)
        if dx == 0.0 and dy == 0.0:
            return False
        self.pose = Pose2D(self.pose.x_m + dx, self.pose.y_m + dy, self.pose.theta_rad)
        self.v_mps = 0.0
        self.side_mps = 0.0
        return True

    def hand_force_on_handle(self, robot: Pose2D) -> np.ndarray:
        """Force the hand puts on the handle, in the robot frame (x forward, y left), N."""
        heading_only = np.array([0.0, 0.0, robot.theta_rad])
        return points_in_frame(heading_only, -self.pull_world[None])[0]

    # --- behaviour -------------------------------------------------------------
    def step(self, robot: Pose2D):
        """Advance dt_s given where the robot (and so the handle) is now.

        The follower feels the handle reaction_delay_s late and assumes it keeps
        moving as it did: they steer (Fajen & Warren's damped heading response) and
        pace themselves to bring the hand back to its rest point, and the arm and
        spring turn the remaining gap into the force on the handle.
        """
        t, dt = self.traits, self.dt_s
        mount = robot.compose(HANDLE_MOUNT_X_M, 0.0, 0.0)
        mount_xy = np.array([mount.x_m, mount.y_m])
        self.pull_world = self.k_series * (mount_xy - self.hand_point(mount_xy))
        self._felt.append(mount_xy)
        felt, felt_before = self._felt[1], self._felt[0]
        felt_v = (felt - felt_before) / dt
        predicted = felt + felt_v * t.reaction_delay_s
        # Where the torso should be for the hand to rest at the (predicted) handle.
        speed = float(np.hypot(*felt_v))
        heading_goal = math.atan2(felt_v[1], felt_v[0]) if speed > 0.05 else self.pose.theta_rad
        back = np.array([math.cos(heading_goal), math.sin(heading_goal)])
        left = np.array([-back[1], back[0]])
        target = predicted - back * (t.reach_m + t.trail_m) - left * t.lateral_offset_m
        error = target - np.array([self.pose.x_m, self.pose.y_m])
        c, s = math.cos(self.pose.theta_rad), math.sin(self.pose.theta_rad)
        err_fwd, err_lat = c * error[0] + s * error[1], -s * error[0] + c * error[1]
        # Aim where the handle goes, corrected toward where the torso should be.
        aim = felt_v + t.position_gain_per_s * error
        if float(np.hypot(*aim)) > 0.05:
            heading_goal = math.atan2(aim[1], aim[0])
        v_ff = c * felt_v[0] + s * felt_v[1]
        v_des = min(max(v_ff + t.position_gain_per_s * err_fwd, 0.0), t.max_speed_mps)
        self.v_mps += (v_des - self.v_mps) * (1.0 - math.exp(-dt / t.speed_tau_s))
        self.v_mps = min(max(self.v_mps + t.speed_noise_mps * math.sqrt(dt)
                             * float(self.rng.standard_normal()), 0.0), t.max_speed_mps)
        err = wrap_angle(self.pose.theta_rad - heading_goal)
        w_dot = -t.heading_damping * self.w_radps - t.heading_stiffness * err
        self.w_radps += w_dot * dt + t.heading_drift_radps * math.sqrt(dt) * \
            float(self.rng.standard_normal())
        self.side_mps = t.side_step_gain_per_s * err_lat
        self.pose = self.pose.compose(self.v_mps * dt, self.side_mps * dt, self.w_radps * dt)
        stride_hz = t.stride_hz_per_mps * self.v_mps + 0.25 * (self.v_mps > 0.05)
        self.phase = (self.phase + 2.0 * math.pi * stride_hz * dt) % (2.0 * math.pi)
        self.time_s += dt
