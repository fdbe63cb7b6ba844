"""Read session bags into per-step episode arrays for the offline trainers.

A bag is split into episodes by /episode events; inside an episode the steps
are the wheel commands (one per 250 ms). At each step boundary every other
stream is sampled at its latest message up to SAMPLE_TOLERANCE_NS after the
boundary. Memory stays bounded: a bag is read in time order and each episode
is assembled and handed on at its STOP event; depth frames are decoded, and
optionally reduced (e.g. to a VAE latent), one at a time. Only what was asked
is decoded: a participant filter passes over everyone else's bags and episodes
before any of their data is read.

Bad input never passes silently: a bag that cannot be read raises
DatasetError naming the bag; an episode is skipped, and recorded in the
Report with a reason naming the bag, topic and time, when it has:
- a missing stream, a stream that drops out, or messages out of order;
- non-finite values;
- a wheel command the B2 driver would refuse (guide_common.command: a
  non-finite value, a stop degree outside [0, 1], a wheel speed beyond the
  contract's reject_wheel_radps) or a stop command followed by motion inside
  the episode (a step would be lost); a command the driver clamps is read as
  the clamped speed it executed;
- depth that is not what the camera records: a format string other than
  COMPRESSED_DEPTH_FORMAT, a corrupt compressedDepth header, a PNG that is
  not single-channel 16-bit, or an image size outside ReadLimits.depth_shapes
  (or differing inside the episode);
- no STOP: a START follows it, the bag ends, or it runs longer than
  ReadLimits.max_episode_s (its buffers are released as soon as it does).

A bag whose recorder was killed (an MCAP without its footer and summary, maybe
without metadata.yaml) is not an error: guide_common.bag_recovery streams it up
to the first record the file does not hold whole. Its episodes with a STOP are
read as from any bag, the one in progress is skipped as 'truncated: the
recorder stopped mid-episode', and the Report lists the bag as recovered,
saying where and why it ended. Messages then come in file order, not merged by
log time (the same for a recorder's bag).
"""

from contextlib import contextmanager
from dataclasses import dataclass, field
import json
import math
import pathlib
import struct
import sys

import numpy as np
from rosbags.rosbag2 import Reader

from guide_common import bag_layout as layout
from guide_common import paper
from guide_common.bag_recovery import Recovery, recoverable_mcap
from guide_common.command import CommandRefused, judge_command
from guide_common.depth_codec import COMPRESSED_DEPTH_FORMAT, DepthCodecError, decode_png
from guide_common.geometry import Pose2D, yaw_of_quaternion

SAMPLE_TOLERANCE_NS = 60_000_000
"""A stream's sample at a boundary may arrive this late (DDS delivery, timer jitter)."""
MAX_STALENESS_NS = 600_000_000
"""A sample older than this at a boundary means the stream dropped out."""
MAX_EPISODE_S = 2.0 * paper.COLLECT_EPISODE_MAX_S
"""An episode without STOP for longer than this is dropped and its buffers released, s."""
DEPTH_SHAPES = ((paper.DEPTH_HEIGHT_PX, paper.DEPTH_WIDTH_PX),
                (paper.DEPTH_HEIGHT_PX // 8, paper.DEPTH_WIDTH_PX // 8))
"""Accepted (height, width) of recorded depth: the camera's 640 x 480, and the 80 x 60 that the
offline collector renders with depth_step=8 (bags/sample, the tests' datasets)."""

NEVER_STOPPED = 'the episode never stopped (recording cut short?)'
"""Why an episode whose bag ends inside it is skipped (a bag read whole)."""

_DEPTH_HEADER = struct.Struct('<iff')
_DEPTH_HEADER_PNG = 1
_PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


class DatasetError(RuntimeError):
    """A bag that cannot be read; the message names the bag (and topic and time)."""


@dataclass
class Episode:
    """One episode's per-step arrays. T steps, T + 1 boundaries.

    action (T, 2): commanded (left, right) wheel speeds, rad/s, held over step k.
    robot_motion (T, 3): robot (dx, dy, dtheta) over step k in the robot frame at its start
        (m, m, rad), from motion capture.
    relative_pose (T + 1, 3): person (x, y, theta) in the robot frame at each boundary.
    force (T + 1, 2): handle force the user applies (x, y), N.
    depth (T + 1, ...): depth images (uint16 mm) or whatever depth_transform made of them
        (only the first depth_frames of them when the reader was asked for fewer).
    robot_pose, human_pose (T + 1, 3): mocap poses in the mocap frame.
    time_s (T + 1,): boundary times from the episode start, s.
    """

    bag: str
    participant_id: str
    episode_id: int
    action: np.ndarray
    robot_motion: np.ndarray
    relative_pose: np.ndarray
    force: np.ndarray
    depth: np.ndarray | None
    robot_pose: np.ndarray
    human_pose: np.ndarray
    time_s: np.ndarray

    @property
    def steps(self) -> int:
        return len(self.action)


@dataclass(frozen=True)
class ReadLimits:
    """What the reader accepts; an episode outside these is skipped with a reason."""

    depth_shapes: tuple = DEPTH_SHAPES
    """Accepted (height, width) of the depth images."""
    max_episode_s: float = MAX_EPISODE_S
    """Longest episode, START to STOP, s."""

    def __post_init__(self):
        if not (math.isfinite(self.max_episode_s) and self.max_episode_s > 0):
            raise ValueError(f'max_episode_s must be finite and > 0, not {self.max_episode_s}')
        shapes = tuple(tuple(int(v) for v in shape) for shape in self.depth_shapes)
        if not shapes or any(len(sh) != 2 or min(sh) <= 0 for sh in shapes):
            raise ValueError(f'depth_shapes must be (height, width) pairs, not '
                             f'{self.depth_shapes}')
        object.__setattr__(self, 'depth_shapes', shapes)


@dataclass
class Report:
    episodes: int = 0
    steps: int = 0
    skipped: list = field(default_factory=list)
    """(bag, episode_id, reason) of every episode left out."""
    recovered: list = field(default_factory=list)
    """(bag, what was read) of every bag read by the recovery read (bag_recovery)."""

    def skip(self, bag, episode_id, reason):
        self.skipped.append((str(bag), episode_id, reason))

    def recover(self, bag, what):
        self.recovered.append((str(bag), what))

    def summary(self):
        lines = [f'{self.episodes} episodes ({self.steps} steps) read, '
                 f'{len(self.skipped)} skipped']
        lines += [f'  recovered {bag}: {what}' for bag, what in self.recovered]
        lines += [f'  skipped {bag} episode {ep}: {why}' for bag, ep, why in self.skipped]
        return '\n'.join(lines)


def _pose(msg):
    p = msg.pose.position
    return (p.x, p.y, yaw_of_quaternion(msg.pose.orientation))


def _stamp_text(ns):
    return f'{ns / 1e9:.3f} s'


class _EpisodeBuffer:
    def __init__(self, bag, event, t_ns, latest):
        self.bag = bag
        self.start_ns = t_ns
        self.episode_id = int(event.episode_id)
        self.participant_id = event.participant_id
        # A sensor's last message before START is its state when the episode begins.
        self.streams = {topic: [latest[topic]] if topic in latest and topic != layout.WHEEL_CMD
                        else [] for topic in layout.TOPICS}
        self.problem = None

    def add(self, topic, t_ns, value):
        stream = self.streams[topic]
        if stream and t_ns < stream[-1][0]:
            self.problem = self.problem or f'{topic} out of order at {_stamp_text(t_ns)}'
        stream.append((t_ns, value))

    def release(self):
        """Drop every buffered message (the episode is not kept)."""
        self.streams = {topic: [] for topic in self.streams}


def _sample_indices(stream, times_ns, topic):
    """Index of the latest message at or before each boundary (+ tolerance)."""
    stamps = np.array([t for t, _ in stream], dtype=np.int64)
    idx = np.searchsorted(stamps, np.asarray(times_ns) + SAMPLE_TOLERANCE_NS, side='right') - 1
    if idx[0] < 0:
        raise ValueError(f'{topic} has no message before {_stamp_text(times_ns[0])}')
    ages = np.asarray(times_ns) - stamps[idx]
    if ages.max() > MAX_STALENESS_NS:
        k = int(ages.argmax())
        raise ValueError(f'{topic} dropped out: {ages[k] / 1e9:.2f} s without a message at '
                         f'{_stamp_text(times_ns[k])}')
    return idx


def _sample(stream, times_ns, topic):
    """Latest value at or before each boundary (+ tolerance)."""
    return [stream[i][1] for i in _sample_indices(stream, times_ns, topic)]


def _executed_commands(stream):
    """Each moving step's (receive time ns, (left, right) executed rad/s, header stamp ns).

    The commands are judged by the command contract, as the base judged them: a
    refused one skips the episode, a clamped one is what the base executed; a stop
    followed by motion inside the episode skips it too (a step would span the stop).
    """
    moving, stopped_at = [], None
    for t_ns, (left, right, stop_degree, stamp_ns) in stream:
        where = f'{layout.WHEEL_CMD} at {_stamp_text(t_ns)}'
        try:
            verdict = judge_command(left, right, stop_degree)
        except CommandRefused as refusal:
            raise ValueError(f'{where}: {refusal}') from None
        if verdict.stop:
            stopped_at = stopped_at if stopped_at is not None else t_ns
        elif stopped_at is not None:
            raise ValueError(f'{where}: motion after a stop command at {_stamp_text(stopped_at)} '
                             'inside the episode (a step would span the stop)')
        else:
            moving.append((t_ns, (verdict.left_radps, verdict.right_radps), stamp_ns))
    return moving


def _check_depth(t_ns, value, limits: ReadLimits):
    """Check a compressedDepth message's format and header; return its bytes."""
    fmt, data = value
    where = f'{layout.DEPTH} at {_stamp_text(t_ns)}'
    if fmt != COMPRESSED_DEPTH_FORMAT:
        raise ValueError(f'{where}: format {fmt!r}, expected {COMPRESSED_DEPTH_FORMAT!r}')
    if len(data) < _DEPTH_HEADER.size + len(_PNG_SIGNATURE):
        raise ValueError(f'{where}: compressedDepth data too short ({len(data)} bytes)')
    kind, p0, p1 = _DEPTH_HEADER.unpack_from(data)
    if kind != _DEPTH_HEADER_PNG or not (math.isfinite(p0) and math.isfinite(p1)):
        raise ValueError(f'{where}: corrupt compressedDepth header (format {kind}, '
                         f'parameters {p0}, {p1})')
    if data[_DEPTH_HEADER.size:_DEPTH_HEADER.size + len(_PNG_SIGNATURE)] != _PNG_SIGNATURE:
        raise ValueError(f'{where}: corrupt compressedDepth header (no PNG after it)')
    return data


def _decode_depth(t_ns, data, limits: ReadLimits, shape):
    where = f'{layout.DEPTH} at {_stamp_text(t_ns)}'
    try:
        image = decode_png(data)
    except DepthCodecError as err:
        raise ValueError(f'{where}: {err}') from None
    if image.ndim != 2:
        raise ValueError(f'{where}: a {image.shape[2]}-channel image, expected one channel '
                         '(16UC1)')
    if image.shape not in limits.depth_shapes:
        accepted = ', '.join(f'{w} x {h}' for h, w in limits.depth_shapes)
        raise ValueError(f'{where}: image {image.shape[1]} x {image.shape[0]}, expected '
                         f'{accepted}')
    if shape is not None and image.shape != shape:
        raise ValueError(f'{where}: image {image.shape[1]} x {image.shape[0]} inside an '
                         f'episode of {shape[1]} x {shape[0]}')
    return image


def _assemble(buf: _EpisodeBuffer, stop_ns, depth_transform, limits: ReadLimits,
              depth_frames=None):
    if buf.problem:
        raise ValueError(buf.problem)
    for topic in layout.REQUIRED:
        if topic == layout.DEPTH and depth_transform is False:
            continue
        if not buf.streams[topic]:
            raise ValueError(f'no {topic} messages in the episode')
    cmds = _executed_commands(buf.streams[layout.WHEEL_CMD])
    if len(cmds) < 2:
        raise ValueError(f'{layout.WHEEL_CMD}: fewer than two moving commands')
    stamps = np.array([stamp for _, _, stamp in cmds], dtype=np.int64)
    if np.any(np.diff(stamps) <= 0):
        k = int(np.argmin(np.diff(stamps)))
        later, earlier = _stamp_text(int(stamps[k + 1])), _stamp_text(int(stamps[k]))
        raise ValueError(f'{layout.WHEEL_CMD} steps out of order: header stamp {later} '
                         f'follows {earlier}')
    times = np.array([t for t, _, _ in cmds] + [stop_ns], dtype=np.int64)
    action = np.array([wheels for _, wheels, _ in cmds], dtype=np.float64)
    robot = np.array(_sample(buf.streams[layout.MOCAP_ROBOT], times, layout.MOCAP_ROBOT))
    human = np.array(_sample(buf.streams[layout.MOCAP_HUMAN], times, layout.MOCAP_HUMAN))
    force = np.array(_sample(buf.streams[layout.HANDLE_FORCE], times, layout.HANDLE_FORCE))
    rel = np.array([Pose2D(*r).relative(Pose2D(*h)) for r, h in zip(robot, human)])
    motion = np.array([Pose2D(*robot[k]).relative(Pose2D(*robot[k + 1]))
                       for k in range(len(action))])
    for name, arr in ((layout.WHEEL_CMD, action), (layout.MOCAP_ROBOT, robot),
                      (layout.MOCAP_HUMAN, human), (layout.HANDLE_FORCE, force)):
        if not np.all(np.isfinite(arr)):
            k = int(np.argwhere(~np.isfinite(arr))[0][0])
            raise ValueError(f'non-finite {name} value at {_stamp_text(int(times[k]))}')
    depth = None
    if depth_transform is not False:
        for t_ns, value in buf.streams[layout.DEPTH]:
            _check_depth(t_ns, value, limits)
        stream = buf.streams[layout.DEPTH]
        frames, shape = [], None
        for i in _sample_indices(stream, times, layout.DEPTH)[:depth_frames]:
            t_ns, (_, data) = stream[i]
            image = _decode_depth(t_ns, data, limits, shape)
            shape = image.shape
            frames.append(depth_transform(image) if depth_transform else image)
        depth = np.stack(frames)
    return Episode(bag=str(buf.bag), participant_id=buf.participant_id,
                   episode_id=buf.episode_id, action=action, robot_motion=motion,
                   relative_pose=rel, force=force, depth=depth, robot_pose=robot,
                   human_pose=human, time_s=(times - times[0]) / 1e9)


def _decode(store, topic, raw, msgtype):
    msg = store.deserialize_cdr(raw, msgtype)
    if topic in (layout.MOCAP_ROBOT, layout.MOCAP_HUMAN):
        return _pose(msg)
    if topic == layout.HANDLE_FORCE:
        return (msg.wrench.force.x, msg.wrench.force.y)
    if topic == layout.WHEEL_CMD:
        stamp = msg.header.stamp.sec * 10 ** 9 + msg.header.stamp.nanosec
        return (msg.left_wheel_radps, msg.right_wheel_radps, msg.stop_degree, stamp)
    if topic == layout.DEPTH:
        return (msg.format, bytes(msg.data))
    return msg


def read_bag(path, depth_transform=None, report: Report | None = None,
             limits: ReadLimits = ReadLimits(), participants=None, depth_frames=None):
    """Yield the good episodes of one bag; skipped ones go to report.

    depth_transform: None keeps uint16 images, False skips depth, or a function
    applied to each decoded image (e.g. downsampling, a VAE encoder).
    depth_frames: decode only each episode's first depth_frames frames (None: all; the
    CMA-ES start bank reads one). Every message is still checked for its stamp and
    format; a later frame is not decoded, so a corrupt PNG there goes unnoticed.
    limits: what a kept episode must satisfy (ReadLimits).
    participants: ids to keep (None: all). The episode of anyone else is passed
    over from its START: none of its messages is decoded, buffered or checked,
    and it is neither counted nor reported.
    """
    path = pathlib.Path(path)
    report = report if report is not None else Report()
    wanted = set(layout.TOPICS)
    if depth_transform is False:
        wanted.discard(layout.DEPTH)
    scan = _BagScan(path, report, limits, depth_transform, participants, depth_frames)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as err:
        recovery = _recovery(path, err)
        yield from scan.episodes(recovery.records(wanted), ended=lambda: _cut_reason(recovery))
        report.recover(path, _recovered_text(recovery))
        return
    try:
        missing = [t for t in (layout.EPISODE, layout.WHEEL_CMD) if t not in reader.topics]
        if missing:
            raise DatasetError(f'{path}: not a guide session bag: no {", ".join(missing)}')
        conns = [c for c in reader.connections if c.topic in wanted]
        yield from scan.episodes(reader.messages(connections=conns))
    finally:
        reader.close()


def _recovery(path, err) -> Recovery:
    """Return the recovery read of a bag rosbags cannot open; DatasetError if it is none."""
    mcap = recoverable_mcap(path)
    if mcap is None:
        raise DatasetError(f'{path}: cannot open the bag ({type(err).__name__}: {err})') from err
    return Recovery(mcap)


def _cut_reason(recovery: Recovery):
    if recovery.complete:
        return NEVER_STOPPED
    return f'truncated: the recorder stopped mid-episode ({recovery.end})'


def _recovered_text(recovery: Recovery):
    last = f' up to {_stamp_text(recovery.last_ns)}' if recovery.last_ns is not None else ''
    return f'{recovery.messages} messages{last}; {recovery.end}'


class _BagScan:
    """One pass over a bag's messages: the episode being buffered and the state before it."""

    def __init__(self, path, report, limits, depth_transform, participants,
                 depth_frames=None):
        self.path, self.report, self.limits = path, report, limits
        self.depth_transform, self.participants = depth_transform, participants
        self.depth_frames = depth_frames
        self.store = layout.typestore()
        self.max_episode_ns = int(limits.max_episode_s * 1e9)
        self.buf = None
        self.passed_over = None  # START time of another participant's episode, passed over
        self.latest = {}

    def episodes(self, messages, ended=lambda: NEVER_STOPPED):
        """Yield the good episodes of (connection, time, raw) messages; report the rest.

        ended: why the messages ended, for the episode they end inside.
        """
        path, t_ns = self.path, None
        try:
            for conn, t_ns, raw in messages:
                episode = self._message(conn, t_ns, raw)
                if episode is not None:
                    yield episode
        except DatasetError:
            raise
        except Exception as err:
            where = f' after {_stamp_text(t_ns)}' if t_ns is not None else ''
            raise DatasetError(f'{path}: the bag is truncated or corrupted{where} '
                               f'({type(err).__name__}: {err})') from err
        if self.buf is not None:
            self.report.skip(path, self.buf.episode_id, f'{path}: {layout.EPISODE} after '
                             f'START at {_stamp_text(self.buf.start_ns)}: {ended()}')

    def _message(self, conn, t_ns, raw):
        """Take one message; return the episode it completes, if any."""
        if self.passed_over is not None:
            if t_ns - self.passed_over > self.max_episode_ns:
                self.passed_over = None  # as a dropped episode: what follows is state
            elif conn.topic != layout.EPISODE:
                return None
        try:
            value = _decode(self.store, conn.topic, raw, conn.msgtype)
        except Exception as err:
            raise DatasetError(f'{self.path}: cannot decode {conn.topic} at '
                               f'{_stamp_text(t_ns)}: {err}') from err
        if self.buf is not None and t_ns - self.buf.start_ns > self.max_episode_ns:
            self._drop(f'{self.path}: {conn.topic} at {_stamp_text(t_ns)}: no STOP '
                       f'{self.limits.max_episode_s:.0f} s after START at '
                       f'{_stamp_text(self.buf.start_ns)} (episode dropped)')
        if conn.topic == layout.EPISODE:
            return self._event(value, t_ns)
        if self.buf is not None:
            self.buf.add(conn.topic, t_ns, value)
        else:
            self.latest[conn.topic] = (t_ns, value)
        return None

    def _drop(self, reason):
        self.report.skip(self.path, self.buf.episode_id, reason)
        self.buf.release()
        self.buf = None

    def _event(self, value, t_ns):
        """Take an episode event; return the episode a STOP completes, if it is good."""
        path = self.path
        if value.event == value.START:
            if self.buf is not None:
                self._drop(f'{path}: {layout.EPISODE} at {_stamp_text(t_ns)}: no STOP before '
                           'the next START')
            self.passed_over = None
            if self.participants is None or value.participant_id in self.participants:
                self.buf = _EpisodeBuffer(path, value, t_ns, self.latest)
            else:
                self.passed_over = t_ns
            return None
        if self.passed_over is not None:
            self.passed_over = None
            return None
        if self.buf is None:
            return None
        done, self.buf = self.buf, None
        if value.event == value.ABORT:
            self.report.skip(path, done.episode_id, f'{path}: {layout.EPISODE} at '
                             f'{_stamp_text(t_ns)}: aborted: {value.reason}')
            return None
        try:
            episode = _assemble(done, t_ns, self.depth_transform, self.limits,
                                self.depth_frames)
        except ValueError as err:
            self.report.skip(path, done.episode_id, f'{path}: {err}')
            return None
        self.report.episodes += 1
        self.report.steps += episode.steps
        return episode


def _is_bag(folder):
    """Tell a bag: metadata.yaml, or one .mcap without it (a killed recorder's bag)."""
    return (folder / 'metadata.yaml').exists() or len(list(folder.glob('*.mcap'))) == 1


def find_bags(root):
    """Every rosbag2 bag (_is_bag) at or below root, sorted."""
    root = pathlib.Path(root)
    if _is_bag(root):
        return [root]
    folders = {p.parent for p in root.rglob('metadata.yaml')} | \
        {p.parent for p in root.rglob('*.mcap')}
    return sorted(f for f in folders if _is_bag(f))


def collected_participant(bag, _listed=None):
    """Return the participant whose session the offline collector wrote to bag, or None.

    collect writes each participant's session to <dataset>/<id>/ and lists the
    ids in <dataset>/participants.json; a bag so named and listed holds that
    participant's episodes only. Any other bag (a live session's) gives None.
    _listed caches the ids listed per dataset folder.
    """
    bag = pathlib.Path(bag)
    listed = {} if _listed is None else _listed
    if bag.parent not in listed:
        try:
            ids = json.loads((bag.parent / 'participants.json').read_text())['participants']
        except (OSError, ValueError, KeyError, TypeError):
            ids = {}
        listed[bag.parent] = set(ids) if isinstance(ids, dict) else set()
    return bag.name if bag.name in listed[bag.parent] else None


def bag_participants(bag, _listed=None) -> set:
    """Return the ids of the participants with an episode in bag, without decoding any data.

    A collected bag's is its name (collected_participant); for any other bag the
    /episode events alone are read. Raises DatasetError for a bag that cannot be read.
    """
    named = collected_participant(bag, _listed)
    if named is not None:
        return {named}
    store = layout.typestore()
    try:
        with _episode_events(pathlib.Path(bag)) as events:
            return {store.deserialize_cdr(raw, conn.msgtype).participant_id
                    for conn, _, raw in events}
    except Exception as err:
        raise DatasetError(f'{bag}: cannot read the bag ({type(err).__name__}: {err})') from err


@contextmanager
def _episode_events(bag):
    """Yield the /episode messages of bag: by rosbags' Reader, or the recovery read."""
    try:
        reader = Reader(bag)
        reader.open()
    except Exception:
        mcap = recoverable_mcap(bag)
        if mcap is None:
            raise
        yield Recovery(mcap).records({layout.EPISODE})
        return
    try:
        yield reader.messages(connections=[c for c in reader.connections
                                           if c.topic == layout.EPISODE])
    finally:
        reader.close()


def dataset_participants(roots) -> dict:
    """Return {participant id: [bags]} of every bag under roots (see bag_participants).

    Raises DatasetError when there is no bag under roots or one cannot be read.
    """
    if isinstance(roots, (str, pathlib.Path)):
        roots = [roots]
    bags = [b for root in roots for b in find_bags(root)]
    if not bags:
        raise DatasetError(f'no rosbag2 bags under {", ".join(map(str, roots))}')
    found, listed = {}, {}
    for bag in bags:
        for pid in sorted(bag_participants(bag, listed)):
            found.setdefault(pid, []).append(bag)
    return dict(sorted(found.items()))


def _over_bags(bags, show_progress):
    """Yield bags, with a progress bar on stderr when it is a terminal and show_progress."""
    if not show_progress or not sys.stderr.isatty():
        yield from bags
        return
    from tqdm import tqdm

    with tqdm(bags, unit='bag', desc='reading bags', file=sys.stderr) as bar:
        yield from bar


def read_dataset(roots, depth_transform=None, report: Report | None = None,
                 participants=None, limits: ReadLimits = ReadLimits(),
                 show_progress: bool = True, depth_frames=None):
    """Yield episodes from every bag under roots (depth_frames: as read_bag's).

    participants: ids to keep (None: all), filtered before anything is decoded:
    a collected bag of someone else (collected_participant) is not opened, and
    in any other bag another participant's episodes are passed over (read_bag).
    show_progress: a progress bar over the bags on stderr, when it is a terminal.
    """
    if isinstance(roots, (str, pathlib.Path)):
        roots = [roots]
    bags = [b for root in roots for b in find_bags(root)]
    if not bags:
        raise DatasetError(f'no rosbag2 bags under {", ".join(map(str, roots))}')
    if participants is not None:
        participants = set(participants)
        listed = {}
        bags = [b for b in bags
                if collected_participant(b, listed) in participants | {None}]
    for bag in _over_bags(bags, show_progress):
        yield from read_bag(bag, depth_transform, report, limits, participants, depth_frames)


def load_traits(root):
    """Return the participants.json of an offline dataset (None for real sessions)."""
    path = pathlib.Path(root) / 'participants.json'
    return json.loads(path.read_text()) if path.exists() else None
