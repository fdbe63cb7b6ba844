"""The policy controller's core, without ROS: HPPN states and a goal in, wheel commands out.

policy_controller_node wires it to topics; the tests drive it with plain
arrays. One episode runs like this:

1. No goal: every decision is a stop (wheels 0, stop degree 1).
2. A goal arrives (set_goal). With a fresh HPPN state at hand (and, with
   stop_on_stale_input, one that the HPPN stepped on fresh depth and force:
   an episode started on stale input would only abort at its first step, as
   it does while the camera or the handle is still starting) the core
   starts an episode: it emits START (hppn_node resets its state and its
   episode frame to the robot's pose at that moment), places the goal and
   acts at once on the state the HPPN resets to (zero hidden values, the
   person where the last state predicted them), so the HPPN's first step
   after the reset already uses the policy's first action, as in the offline
   simulator (guide_policy.simulate).
3. Every fresh state after the reset (stamped after START, its step count
   restarted) gives one command: the policy's wheel speeds through the one
   action mapping, clipped to the command contract's max_wheel_radps.
4. The episode ends with STOP when the policy's stop degree exceeds 0.5, when
   the person's progress reaches the goal's end, or at max_steps commands;
   with ABORT on a state older than stale_steps steps (or stamped ahead of this
   clock by more than the command contract's stamp tolerance), on any non-finite value
   (state, response, action), on a state whose depth or force input was stale
   (stop_on_stale_input), or when hppn_node does not confirm the reset. After
   an ABORT only a new goal moves the robot again.
5. With person_check (the default; not for the classical guide, which has only the
   camera), once a depth image has come every step judges the HPPN's person against
   the depth camera's (guide_policy.person_trust): a stop with more than stop_left_m
   of the goal ahead by measurement is refused (never with the robot at the goal's end),
   and while it refuses or the estimate is not trusted the robot guides slower (on
   the camera's person where the camera disagrees); each such step is a WARN.

Goal frames (the frame_id of the nav_msgs/Path):

- `goal_start` (or empty): the goal in its own frame, starting at (0, 0)
  heading +x (goal_paths.user_test_paths()); placed when the episode starts at
  the person's predicted position, heading the robot's way (goal_start_pose):
  a person holding the handle stands behind the robot facing where it faces,
  and the HPPN's heading estimate of a standing person is the least reliable
  thing it gives (in the user test 0.25 rad sd where people stand within 0.03
  rad of the robot's heading; each 0.1 rad turns a 4 m goal 0.4 m at its end).
- `hppn_episode`: taken as is, in the frame of the episode this goal starts
  (the robot's pose at START is the origin, x forward).

Any other frame is refused (a WARN decision, no episode).
"""

from dataclasses import dataclass, field
import math

import numpy as np

from guide_common import paper
from guide_common.command import MAX_WHEEL_RADPS, STAMP_TOLERANCE_S
from guide_common.geometry import compose_poses, relative_poses
from guide_policy import goal_paths, linear_policy
from guide_policy.person_trust import (
    DISAGREES,
    NO_CAMERA,
    MeasuredProgress,
    TrustConfig,
    judge,
    slowed,
)
from guide_policy.policy import Observation

GOAL_START_FRAME = 'goal_start'
EPISODE_FRAME = 'hppn_episode'
GOAL_FRAMES = ('', GOAL_START_FRAME, EPISODE_FRAME)

OK, WARN, ERROR = 0, 1, 2
"""Decision levels, the values of diagnostic_msgs/DiagnosticStatus."""

START, STOP, ABORT = 0, 1, 2
"""Episode events, the values of guide_msgs/EpisodeEvent."""


@dataclass(frozen=True)
class State:
    """What the controller reads of one hppn/state message.

    stamp_s: its header stamp, s; step: steps since the HPPN's reset; hidden
    (144,); human_pose (3,): the predicted person pose in base_link (m, m,
    rad); robot_pose (3,): the dead-reckoned robot pose in the episode frame;
    response (18,) or None: the force and depth latent of the same step
    (hppn/response), needed by the baseline only; person_xy (2,) or None: the person
    as the depth camera saw them at that step (guide_hppn.depth_person), m, base_link,
    needed by the classical guide only; any non-finite value there means "not seen";
    odom_pose (3,) or None: the wheel odometry's pose (m, m, rad, its own frame) at that
    step, which the classical guide pursues on (the HPPN's robot_pose is its learnt
    motion model's).
    """

    stamp_s: float
    step: int
    hidden: np.ndarray
    human_pose: np.ndarray
    robot_pose: np.ndarray
    depth_stale: bool = False
    force_stale: bool = False
    response: np.ndarray | None = None
    person_xy: np.ndarray | None = None
    odom_pose: np.ndarray | None = None

    def finite(self):
        parts = [self.hidden, self.human_pose, self.robot_pose, [self.stamp_s]]
        if self.response is not None:
            parts.append(self.response)
        if self.odom_pose is not None:
            parts.append(self.odom_pose)
        return all(np.all(np.isfinite(np.asarray(p, dtype=np.float64))) for p in parts)


@dataclass(frozen=True)
class Event:
    """An EpisodeEvent to publish: kind (START, STOP, ABORT), episode id, reason."""

    kind: int
    episode_id: int
    reason: str = ''


@dataclass
class Decision:
    """What the node does now.

    command: (left, right, stop_degree) to publish on wheel_cmd, or None (nothing
    this time); events: EpisodeEvents to publish before it, in order; level and
    message: the decision for /diagnostics.
    """

    command: tuple | None
    level: int
    message: str
    events: list = field(default_factory=list)


STOP_COMMAND = (0.0, 0.0, 1.0)
HOLD_STEPS = 1.4
"""A state this many steps late gets the last command repeated (the driver's watchdog: 2)."""


MAX_GOAL_LENGTH_M = 100.0
"""Longest goal taken, m: ten times what an episode can drive (EPISODE_CAP_STEPS at the
fastest wheels, about 9.4 m). A longer one is in the wrong units or a fault, and its
resampling at GOAL_SPACING_M would take memory without bound (1e6 m: 5e7 points)."""


class GoalError(ValueError):
    """A goal path refused; the message says why."""


def goal_from_path(xy, frame_id):
    """Check a goal path (N, 2), m, and its frame; return it as float64, or raise GoalError."""
    xy = np.asarray(xy, dtype=np.float64)
    if frame_id not in GOAL_FRAMES:
        raise GoalError(f'goal in frame {frame_id!r}; expected {GOAL_START_FRAME!r} (or empty) '
                        f'or {EPISODE_FRAME!r}')
    if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2:
        raise GoalError(f'a goal needs at least 2 points, got {len(xy)}')
    if not np.all(np.isfinite(xy)):
        raise GoalError('non-finite goal point')
    length = goal_paths.goal_length(xy[None])[0]
    if length < 2 * goal_paths.GOAL_SPACING_M:
        raise GoalError('goal shorter than 4 cm')
    if not length <= MAX_GOAL_LENGTH_M:
        raise GoalError(f'goal {length:.3g} m long; at most {MAX_GOAL_LENGTH_M:g} m')
    return xy


def goal_start_pose(person_pose):
    """Return where a goal_start goal begins: the person's position, the robot's heading."""
    person = np.asarray(person_pose, dtype=np.float64)
    return np.array([person[0], person[1], 0.0])


def person_seen(person_xy):
    """Return a depth camera's person (2,), m, as a guide reads it: NaN where not seen.

    None, a wrong shape or any non-finite value is "not seen".
    """
    xy = np.full(2, np.nan) if person_xy is None else np.asarray(person_xy, dtype=np.float64)
    if xy.shape != (2,) or not np.all(np.isfinite(xy)):
        return np.full(2, np.nan)
    return xy


class StopAtEnd:
    """A guide that also stops when its goal's end is reached, as ControllerCore does.

    Wrapped around a guide given to the offline simulator (simulate.run_guide), it
    ends episodes by the controller's rules: the stop degree becomes 1 where
    guide.reached_end(). test_closed_loop_ros and the user test's sim-to-real table wrap
    a guide in it, to compare a robot's loop with the simulator under the controller's
    rule; training stops on the policy's stop degree alone.
    """

    def __init__(self, guide):
        self.guide = guide

    def reset(self, goal_xy):
        self.guide.reset(goal_xy)

    def act(self, obs):
        wheels, stop, points = self.guide.act(obs)
        stop = np.where(self.guide.reached_end(), 1.0, stop)
        return wheels, stop, points

    def reached_end(self):
        return self.guide.reached_end()


def load_kernels(simulator=False):
    """Load (or, on a fresh install, compile) the float64 kernels a robot's guide steps.

    Called as the controller starts, so that the first control step of the first
    episode does not wait for them (seconds to compile, milliseconds from the cache);
    simulator=True adds the CMA-ES simulator's float32 ones (the set-up compiles both).
    """
    for dtype in (np.float64, np.float32) if simulator else (np.float64,):
        goal = np.array([[[0.0, 0.0], [goal_paths.GOAL_SPACING_M, 0.0]]], dtype)
        track = goal_paths.GoalTrack(goal)
        track.immediate(np.zeros((1, 3), dtype), np.zeros(1, dtype))
        track.project(np.zeros((1, 2), dtype), np.zeros(1, dtype))
        track.along(np.zeros((1, 1), dtype))
        linear_policy.map_action(np.zeros((1, 3), dtype))
    if simulator:
        w_t, b = linear_policy.stack(np.zeros((1, linear_policy.PARAMS)))
        linear_policy.act_rows(w_t, b, np.zeros(1, np.int64),
                               np.zeros((1, paper.HIDDEN_SIZE), np.float32),
                               np.zeros((1, paper.GOAL_POINTS, 2), np.float32))


class ControllerCore:
    """Decides every command of the policy controller; see the module docstring."""

    def __init__(self, guide, step_s=paper.STEP_S, stale_steps=2,
                 max_steps=paper.EPISODE_CAP_STEPS, start_timeout_s=1.0, start_retries=3,
                 stop_on_stale_input=True, person_check=True, trust=TrustConfig()):
        if not (step_s > 0 and stale_steps > 0 and max_steps > 0
                and start_timeout_s > 0 and start_retries >= 0):
            raise ValueError('step_s, stale_steps, max_steps and start_timeout_s must be > 0, '
                             'start_retries >= 0')
        load_kernels()
        self.guide = guide
        self.step_s = float(step_s)
        self.stale_s = stale_steps * self.step_s
        self.max_steps = int(max_steps)
        self.start_timeout_s = float(start_timeout_s)
        self.start_retries = int(start_retries)
        self.stop_on_stale_input = bool(stop_on_stale_input)
        self.phase = 'idle'
        self.episode_id = -1
        self.goal = None
        self.goal_frame = ''
        self.placed_goal = None
        self.latest = None
        self.new_state = False
        self.last_published_s = -math.inf
        self.last_command = STOP_COMMAND
        self.outcome = (OK, 'idle: no goal')
        self.steps = 0
        self.start_s = self.start_stamp_s = 0.0
        self.start_tries = 0
        self.action = np.full(2, linear_policy.WHEEL_MID_RADPS)
        self.odom_start = None
        # The person check (guide_policy.person_trust) is for guides that act on the HPPN's
        # person; the classical guide already acts on the camera's.
        self.person_check = bool(person_check) and getattr(guide, 'see', None) is None
        self.trust = trust
        self.camera_present = False
        self.judgement = None
        self.measured = None
        self.refused_stop_steps = 0
        self.episode_check = {}
        """The person check in the last episode: steps judged, untrusted, stops refused, and
        at its end the verdict and the goal left by measurement (m)."""

    # Inputs.

    def set_goal(self, xy, frame_id, now_s):
        """Take a new goal (N, 2) in frame_id; an empty one cancels. Return the Decision."""
        if len(xy) == 0:
            self.goal = None
            if self.phase in ('starting', 'guiding'):
                return self._end(STOP, OK, 'goal cleared', now_s)
            self.phase = 'idle'
            return self._stop(now_s, OK, 'idle: goal cleared', force=True)
        try:
            goal = goal_from_path(xy, frame_id)
        except GoalError as err:
            return self._stop(now_s, WARN, f'refused goal: {err}', force=True)
        events = []
        if self.phase in ('starting', 'guiding'):
            events = self._end(STOP, OK, 'replaced by a new goal', now_s).events
        self.goal, self.goal_frame = goal, frame_id
        self.phase = 'pending'
        decision = self.update(now_s)
        decision.events = events + decision.events
        return decision

    def on_state(self, state: State, now_s):
        """Take a new hppn/state; return the Decision."""
        self.latest, self.new_state = state, True
        self.camera_present = self.camera_present or state.person_xy is not None
        return self.update(now_s)

    # The one decision function.

    def update(self, now_s):
        """Decide what to do now (called on every input and by the watchdog timer)."""
        state, fresh = self.latest, self.new_state
        self.new_state = False
        if self.phase == 'pending':
            if state is None or not self._recent(state, now_s):
                return self._stop(now_s, WARN, 'goal waiting for a fresh hppn/state')
            if not state.finite():
                return self._stop(now_s, ERROR, 'goal waiting: non-finite hppn/state')
            stale = self._stale_inputs(state)
            if stale:
                return self._stop(now_s, WARN, f'goal waiting: the HPPN steps on stale {stale}')
            return self._start(state, now_s)
        if self.phase == 'starting':
            if fresh and self._after_reset(state):
                self.phase = 'guiding'
            elif now_s - self.start_s > self.start_timeout_s:
                if self.start_tries > self.start_retries:
                    return self._end(ABORT, ERROR, 'hppn_node did not reset on START', now_s)
                self.start_tries += 1
                self.start_s = now_s
                decision = self._hold(now_s, 'waiting for hppn_node to reset')
                decision.events = [Event(START, self.episode_id, 'resent')]
                return decision
            else:
                return self._hold(now_s, 'waiting for hppn_node to reset')
        if self.phase == 'guiding':
            if not self._recent(state, now_s):
                return self._end(ABORT, WARN, self._staleness(state, now_s), now_s)
            if not fresh:
                return self._hold(now_s, 'guiding')
            return self._act(state, now_s)
        if state is not None and not self._recent(state, now_s):
            return self._stop(now_s, WARN, f'idle: no goal; hppn/state older than '
                                           f'{self.stale_s:.2f} s')
        return self._stop(now_s, *self.outcome)

    def abort(self, reason, now_s):
        """End a running episode with ABORT (shutdown, operator); return the Decision."""
        if self.phase in ('starting', 'guiding'):
            return self._end(ABORT, WARN, reason, now_s)
        return self._stop(now_s, OK, self.outcome[1], force=True)

    # Episode steps.

    def state_recent(self, now_s):
        """Whether the newest state taken is at most stale_steps steps old at now_s."""
        return self._recent(self.latest, now_s)

    def _recent(self, state, now_s):
        # A state stamped ahead of this clock would stay "recent" for as long as the clock
        # is behind, and the robot would drive on the last command with no state arriving.
        return state is not None and -STAMP_TOLERANCE_S <= now_s - state.stamp_s <= \
            self.stale_s

    def _staleness(self, state, now_s):
        ahead_s = state.stamp_s - now_s
        if ahead_s > STAMP_TOLERANCE_S:
            return f'hppn/state stamped {ahead_s:.2f} s ahead of this clock'
        return f'hppn/state older than {self.stale_s:.2f} s'

    def _stale_inputs(self, state):
        """Name the stale inputs a state was stepped on, when they stop us ('': none)."""
        if not self.stop_on_stale_input:
            return ''
        return ', '.join(n for n, s in (('depth', state.depth_stale),
                                        ('force', state.force_stale)) if s)

    def _after_reset(self, state):
        """Whether a state comes from the HPPN after this episode's START (step restarted)."""
        if state.stamp_s < self.start_stamp_s:
            return False
        return state.step <= (state.stamp_s - self.start_stamp_s) / self.step_s + 1.5

    def _start(self, state, now_s):
        self.episode_id += 1
        self.phase, self.steps = 'starting', 0
        self.start_s = self.start_stamp_s = now_s
        self.start_tries = 1
        # After the reset the episode frame is the robot's pose now: the person is where the
        # last state predicted them relative to the robot.
        person = np.asarray(state.human_pose, dtype=np.float64)
        start_person = getattr(self.guide, 'start_person', None)
        if start_person is not None:
            # A guide with its own sense of the person (the classical guide) places the
            # goal where it sees them, not where the HPPN does.
            person = np.asarray(start_person(state.person_xy), dtype=np.float64)
        goal = self.goal
        if self.goal_frame != EPISODE_FRAME:
            goal = goal_paths.place(goal, goal_start_pose(person))
        self.placed_goal = goal
        self.guide.reset(goal_paths.uniform_goal(goal[None]))
        self.measured = MeasuredProgress(goal, self.trust.lead_m)
        self.judgement = None
        self.episode_check = {'judged_steps': 0, 'untrusted_steps': 0, 'disagrees_steps': 0,
                              'refused_stop_steps': 0} if self.person_check else {}
        self.action = np.full(2, linear_policy.WHEEL_MID_RADPS)
        self.odom_start = None if state.odom_pose is None else \
            np.asarray(state.odom_pose, dtype=np.float64).reshape(3)
        zero = State(state.stamp_s, 0, np.zeros(paper.HIDDEN_SIZE), person, np.zeros(3),
                     response=state.response, person_xy=state.person_xy,
                     odom_pose=state.odom_pose)
        decision = self._act(zero, now_s, absolute=True)
        decision.events = [Event(START, self.episode_id)] + decision.events
        return decision

    def _act(self, state, now_s, absolute=False):
        if not state.finite():
            return self._end(ABORT, ERROR, 'non-finite hppn/state', now_s)
        which = self._stale_inputs(state)
        if which:
            return self._end(ABORT, WARN, f'the HPPN stepped on stale input: {which}', now_s)
        human = state.human_pose if absolute else compose_poses(
            np.asarray(state.robot_pose, dtype=np.float64),
            np.asarray(state.human_pose, dtype=np.float64))
        response = np.zeros(paper.RESPONSE_SIZE) if state.response is None else state.response
        robot = self._robot_pose(state)
        if robot is None:
            return self._end(ABORT, WARN, 'no odometry for a guide that drives on it', now_s)
        seen = person_seen(state.person_xy)
        check = self._check(state, seen)
        if check is not None and check.verdict == DISAGREES:
            # Guide on where the camera sees the person, heading as the HPPN has it.
            own = np.asarray(state.robot_pose, dtype=np.float64)
            human = compose_poses(own, np.array([seen[0], seen[1], state.human_pose[2]]))
        obs = Observation(np.asarray(state.hidden, dtype=np.float64)[None],
                          np.asarray(human, dtype=np.float64)[None],
                          np.asarray(response, dtype=np.float64)[None], self.action[None],
                          robot[None], seen[None])
        wheels, stop, _ = self.guide.act(obs)
        wheels = np.asarray(wheels, dtype=np.float64).reshape(-1)[:2]
        stop = float(np.asarray(stop).reshape(-1)[0])
        if not (np.all(np.isfinite(wheels)) and math.isfinite(stop)):
            return self._end(ABORT, ERROR, 'non-finite policy output', now_s)
        policy_stop = linear_policy.should_stop(stop)
        at_end = bool(np.asarray(self.guide.reached_end()).reshape(-1)[0])
        level, note = OK, ''
        if check is not None:
            left = self.measured.left_m
            notes = []
            refused = (policy_stop or at_end) and left > self.trust.stop_left_m and \
                not self.measured.robot_at_end()
            if refused:
                # Never past the robot at the goal's end: there the stop stands, whatever
                # the measurement says is left.
                self.refused_stop_steps += 1
                self.episode_check['refused_stop_steps'] += 1
                policy_stop = at_end = False
                stop = 0.0
                notes.append(f'stop refused: {left:.1f} m of the goal ahead by measurement '
                             f'(more than {self.trust.stop_left_m:g} m)')
            if refused or not check.trusted:
                # Going on against the guide's own stop, or on a person it cannot place:
                # not at full speed.
                wheels = slowed(wheels, self.trust.slow_mean_radps,
                                getattr(self.guide, 'wheels', linear_policy.WHEEL_RANGE))
                notes.append(f'slower (mean wheel speed at most '
                             f'{self.trust.slow_mean_radps:g} rad/s)')
            if not check.trusted:
                notes.insert(0, self._distrust_text(check))
            if notes:
                level, note = WARN, '; ' + '; '.join(notes)
        if policy_stop:
            return self._end(STOP, OK, f'policy stop (degree {stop:.2f})', now_s)
        if at_end:
            return self._end(STOP, OK, "goal's end reached", now_s)
        if self.steps >= self.max_steps:
            return self._end(STOP, WARN, f'step cap: {self.max_steps} steps', now_s)
        self.steps += 1
        wheels = np.clip(wheels, -MAX_WHEEL_RADPS, MAX_WHEEL_RADPS)
        self.action = wheels
        return self._publish((float(wheels[0]), float(wheels[1]), stop), now_s, level,
                             f'guiding: episode {self.episode_id} step {self.steps}{note}')

    def _check(self, state, seen):
        """Judge the HPPN's person against the camera's; track progress.

        None: nothing to react to (the check off, or no depth image yet).
        """
        if not self.person_check:
            return None
        self.measured.update(np.asarray(state.robot_pose, dtype=np.float64), seen)
        self.judgement = judge(np.asarray(state.human_pose, dtype=np.float64)[:2], seen,
                               self.camera_present, self.trust.agree_m)
        counts = self.episode_check
        if self.judgement.verdict != NO_CAMERA:
            counts['judged_steps'] += 1
            counts['untrusted_steps'] += not self.judgement.trusted
            counts['disagrees_steps'] += self.judgement.verdict == DISAGREES
        counts['verdict'] = self.judgement.verdict
        counts['measured_left_m'] = self.measured.left_m
        return None if self.judgement.verdict == NO_CAMERA else self.judgement

    def _distrust_text(self, check):
        if check.verdict == DISAGREES:
            return (f'person estimate not trusted: the camera sees the person {check.gap_m:.2f}'
                    f" m from the HPPN's (over {self.trust.agree_m:.2f} m), guiding on the "
                    f"camera's")
        return 'person estimate not trusted: the camera does not see the person'

    def _robot_pose(self, state):
        """Return the robot's pose in the episode frame, as the guide reads it.

        By odometry since START for a guide that drives on it (None without odometry),
        else the HPPN's dead reckoning.
        """
        if not getattr(self.guide, 'drives_on_odometry', False):
            return np.asarray(state.robot_pose, dtype=np.float64)
        if state.odom_pose is None or self.odom_start is None:
            return None
        odom = np.asarray(state.odom_pose, dtype=np.float64).reshape(1, 3)
        return relative_poses(self.odom_start[None], odom)[0]

    def _end(self, kind, level, reason, now_s):
        self.phase = 'idle'
        self.judgement = None
        self.goal = None
        self.outcome = (level, f'episode {self.episode_id} ended: {reason}')
        decision = self._stop(now_s, level, self.outcome[1], force=True)
        decision.events = [Event(kind, self.episode_id, reason)]
        return decision

    # Publication.

    def _publish(self, command, now_s, level, message):
        self.last_command, self.last_published_s = command, now_s
        return Decision(command, level, message)

    def _due(self, now_s):
        # A little early, so the timer's jitter never stretches the period past step_s.
        return now_s - self.last_published_s >= 0.9 * self.step_s

    def _hold(self, now_s, message):
        """Repeat the last command when the next state is late (HOLD_STEPS steps).

        Later than one step only: a repeat just before the state would make a
        world that steps on each command (virtual_human) step twice.
        """
        if now_s - self.last_published_s >= HOLD_STEPS * self.step_s:
            return self._publish(self.last_command, now_s, OK, message)
        return Decision(None, OK, message)

    def _stop(self, now_s, level, message, force=False):
        """Stop: at once when the last command moved, else once a step."""
        moving = self.last_command != STOP_COMMAND
        if force or moving or self._due(now_s):
            return self._publish(STOP_COMMAND, now_s, level, message)
        return Decision(None, level, message)
