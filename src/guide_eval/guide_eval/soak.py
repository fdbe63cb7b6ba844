"""soak: a long live data-collection session with faults injected into it.

In guide_eval: it runs the whole collection graph, and its page is a results page.

Runs live_session's graph (the three drivers, a simulated participant, the bag
recorder and random guidance, each its own process) for a set time, with the
B2's simulated controller in this process behind a real pseudo-terminal: the
stop is measured at the motors, not where a node says it is. Every
fault_period_s it waits for the base to move, injects the next fault and times
the motors to rest:

- driver_killed: SIGKILL of stella_b2_driver. Its supervisor stops the base;
  random guidance aborts the episode (no odom); the driver is started again.
- handle_released: the simulated hand lets go (sim/hand_grip false) for hold_s:
  the driver's grip deadman stops the base.
- camera_stalled: xtion_depth frozen (SIGSTOP) for hold_s: random guidance stops
  and aborts the episode (no depth).
- stale_commands: random guidance frozen while commands stamped 10 s ago arrive:
  the driver refuses each, its watchdog stops the base; random guidance, thawed,
  aborts the episode (its own stall).

A fault passes when the motors are at rest within its bound and its evidence (a
/diagnostics status of the stated level and text, or the driver's log line) is
seen. Every process's RSS is sampled; after its first minute it may grow by at
most rss_growth_mb. At the end, between episodes, the session is stopped (the
recorder closes its bag) and the bag is read back: every episode started is
read, or skipped as aborted by a fault.
"""

import dataclasses
import os
import pathlib
import signal
import subprocess
import threading
import time

import numpy as np

from guide_sim.live_session import (
    executable,
    guidance_params,
    ros_args,
    session_nodes,
    wait_until_recording,
)

OK, WARN, ERROR = 0, 1, 2
LEVELS = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR'}
FAULTS = ('driver_killed', 'handle_released', 'camera_stalled', 'stale_commands')
STALE_AGE_S = 10.0
"""Age of the stamps of the stale commands, s."""
MOVING_CV = 20.0
"""Wheel speed (controller units) above which a wheel counts as driven."""


@dataclasses.dataclass(frozen=True)
class Evidence:
    """What must be said about a fault: a log line of `node`, or a diagnostic of its level."""

    node: str
    needle: str
    level: int | None = None  # None: a line in the node's log

    def describe(self):
        where = 'log' if self.level is None else LEVELS[self.level]
        return f'{self.node} {where} "{self.needle}"'


@dataclasses.dataclass(frozen=True)
class SoakConfig:
    minutes: float = 20.0
    fault_period_s: float = 60.0
    hold_s: float = 3.0
    sensor_timeout_s: float = 1.5
    episode_min_s: float = 15.0
    episode_max_s: float = 30.0
    rest_s: float = 2.0
    seed: int = 0
    rss_growth_mb: float = 10.0
    warmup_s: float = 60.0
    sample_period_s: float = 5.0

    def bounds_s(self):
        """Longest time from injection to motors at rest, per fault, s.

        driver_killed: the supervisor stops at once on its pipe's end (the tests: < 1 s).
        handle_released: the grip heartbeat (20 Hz) turns false at once; 1 s with the
        motors' deceleration. camera_stalled: the last frame up to one 0.25 s period before
        the freeze, sensor_timeout_s of silence, the next 0.25 s tick, 0.5 s to rest.
        stale_commands: the watchdog's 0.5 s and 0.1 s of stamp tolerance, 0.5 s to rest.
        """
        return {'driver_killed': 1.0, 'handle_released': 1.0,
                'camera_stalled': self.sensor_timeout_s + 1.0, 'stale_commands': 1.2}


EVIDENCE = {
    'driver_killed': (Evidence('stella_b2_driver', 'the driver is gone (heartbeat pipe '
                               'closed); stop sent'),
                      Evidence('random_guidance', 'aborted: no /odom', ERROR)),
    'handle_released': (Evidence('stella_b2_driver', 'grip released', WARN),),
    'camera_stalled': (Evidence('random_guidance', 'aborted: no /camera/depth', ERROR),),
    'stale_commands': (Evidence('stella_b2_driver', 'refused stale command', WARN),
                       Evidence('random_guidance', 'aborted: random guidance stalled',
                                ERROR)),
}
"""What each fault must leave on /diagnostics (a level) or in a node's log (None)."""


def rss_mb(pid):
    """Resident set size of a process, MB (None once it is gone)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            for line in f:
                if line.startswith('VmRSS:'):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


def rss_growth(samples, warmup_s):
    """Growth and slope of one process's RSS after its first warmup_s.

    samples: [(seconds since the process started, MB)]. Returns (baseline MB, growth MB
    (the largest sample after the warm-up minus the first), slope MB/min (least squares),
    seconds covered), or None with fewer than two samples after the warm-up.
    """
    after = [(t, mb) for t, mb in samples if t >= warmup_s]
    if len(after) < 2:
        return None
    t = np.array([s[0] for s in after])
    mb = np.array([s[1] for s in after])
    slope = float(np.polyfit(t / 60.0, mb, 1)[0]) if np.ptp(t) > 0 else 0.0
    return float(mb[0]), float(mb.max() - mb[0]), slope, float(t[-1] - t[0])


class Processes:
    """The session's nodes as child processes, each with its log file, restartable."""

    def __init__(self, logs: pathlib.Path):
        self.logs = logs
        self.procs = {}
        self.instances = {}
        self.started = {}

    def start(self, package, name, params):
        n = self.instances.get(name, 0)
        self.instances[name] = n + 1
        log = open(self.logs / f'{name}.{n}.log', 'w')
        self.procs[name] = subprocess.Popen(
            [executable(package, name), *ros_args(params)], stdout=log,
            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, start_new_session=True)
        self.started[name] = time.monotonic()
        log.close()
        return self.procs[name]

    def key(self, name):
        return f'{name}#{self.instances[name] - 1}'

    def log_text(self, name, instance=None):
        n = self.instances[name] - 1 if instance is None else instance
        return (self.logs / f'{name}.{n}.log').read_text(errors='replace')

    def signal(self, name, sig):
        proc = self.procs[name]
        if proc.poll() is None:
            os.killpg(proc.pid, sig)

    def alive(self):
        return all(p.poll() is None for p in self.procs.values())

    def stop_all(self, order, deadline_s=20.0):
        """SIGINT in order (the recorder last closes its bag), SIGKILL what stays; codes."""
        codes = {}
        for name in order:
            proc = self.procs.get(name)
            if proc is None:
                continue
            if proc.poll() is None:
                proc.send_signal(signal.SIGINT)
            try:
                codes[name] = proc.wait(deadline_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                codes[name] = f'killed: no exit {deadline_s:.0f} s after SIGINT'
        return codes


class Probe:
    """This process's ROS node: records diagnostics and episodes, publishes the faults."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        from std_msgs.msg import Bool

        from guide_common import ros_util
        from guide_msgs.msg import EpisodeEvent, WheelCommand

        self._rclpy, self._Bool, self._WheelCommand = rclpy, Bool, WheelCommand
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('soak', context=self.context)
        self._lock = threading.Lock()
        self.statuses = []
        self.events = []
        self.stale = False
        self.node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50)
        self.node.create_subscription(EpisodeEvent, 'episode', self._on_event,
                                      ros_util.COMMAND_QOS)
        self.grip_pub = self.node.create_publisher(Bool, 'sim/hand_grip', ros_util.COMMAND_QOS)
        self.cmd_pub = self.node.create_publisher(WheelCommand, 'wheel_cmd',
                                                  ros_util.COMMAND_QOS)
        self.node.create_timer(0.25, self._stale_command)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        try:
            self.executor.spin()
        except Exception:  # the context was shut down under it
            pass

    def _on_diag(self, msg):
        now = time.monotonic()
        with self._lock:
            self.statuses += [(now, s.name, s.level[0] if isinstance(s.level, bytes)
                               else int(s.level), s.message) for s in msg.status]

    def _on_event(self, msg):
        with self._lock:
            self.events.append((time.monotonic(), int(msg.event), int(msg.episode_id),
                                msg.reason))

    def _stale_command(self):
        if not self.stale:
            return
        msg = self._WheelCommand(left_wheel_radps=4.0, right_wheel_radps=4.0, stop_degree=0.0)
        stamp = self.node.get_clock().now().nanoseconds - int(STALE_AGE_S * 1e9)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 10 ** 9)
        msg.header.frame_id = 'base_link'
        self.cmd_pub.publish(msg)

    def grip(self, gripped):
        self.grip_pub.publish(self._Bool(data=bool(gripped)))

    def diagnostic(self, node, level, needle, since):
        with self._lock:
            return next((s for s in self.statuses if s[0] >= since and s[2] == level
                         and s[1].startswith(f'{node}:') and needle in s[3]), None)

    def episode_events(self):
        with self._lock:
            return list(self.events)

    def close(self):
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(timeout=5.0)


def wait_until(condition, deadline_s, interval_s=0.005):
    """Poll condition() until truthy; return (value, seconds waited), value None on timeout."""
    start = time.monotonic()
    while True:
        value = condition()
        if value or time.monotonic() - start > deadline_s:
            return value or None, time.monotonic() - start
        time.sleep(interval_s)


def moving(b2):
    return all(abs(s) > MOVING_CV for s in b2.wheel_speeds_cv())


@dataclasses.dataclass
class FaultResult:
    """One injected fault: when (s into the soak), the time to rest, and its evidence."""

    name: str
    at_s: float
    bound_s: float
    stop_s: float | None = None
    evidence: dict = dataclasses.field(default_factory=dict)
    note: str = ''

    @property
    def passed(self):
        return (self.stop_s is not None and self.stop_s <= self.bound_s
                and bool(self.evidence) and all(self.evidence.values()))


class Soak:
    """The running session and the faults injected into it."""

    EVIDENCE_DEADLINE_S = 10.0
    RESTART_DEADLINE_S = 60.0

    def __init__(self, config: SoakConfig, b2, probe: Probe, procs: Processes, driver_params):
        self.config, self.b2, self.probe, self.procs = config, b2, probe, procs
        self.driver_params = driver_params
        self.bounds = config.bounds_s()
        self.t0 = time.monotonic()
        self.rss = {}

    def sample_memory(self):
        now = time.monotonic()
        for name, proc in self.procs.procs.items():
            mb = rss_mb(proc.pid) if proc.poll() is None else None
            if mb is not None:
                self.rss.setdefault(self.procs.key(name), []).append(
                    (now - self.procs.started[name], mb))

    def _said(self, evidence: Evidence, since):
        if evidence.level is None:
            return evidence.needle in self.procs.log_text(evidence.node, self._instance)
        return self.probe.diagnostic(evidence.node, evidence.level, evidence.needle, since)

    def _evidence(self, result, since, only=None):
        for ev in EVIDENCE[result.name]:
            if only is not None and ev.node != only:
                continue
            found, _ = wait_until(lambda ev=ev: self._said(ev, since), self.EVIDENCE_DEADLINE_S,
                                  interval_s=0.05)
            result.evidence[ev.describe()] = bool(found)

    def inject(self, name) -> FaultResult:
        result = FaultResult(name, time.monotonic() - self.t0, self.bounds[name])
        self._instance = self.procs.instances['stella_b2_driver'] - 1
        since = time.monotonic()
        getattr(self, f'_{name}')(result, since)
        return result

    def _time_to_rest(self, result, since):
        stopped, waited = wait_until(self.b2.is_stopped, 10.0)
        result.stop_s = waited if stopped else None

    def _hold(self, since):
        while time.monotonic() - since < self.config.hold_s:
            time.sleep(0.05)

    def _driver_killed(self, result, since):
        os.kill(self.procs.procs['stella_b2_driver'].pid, signal.SIGKILL)
        self._time_to_rest(result, since)
        self._evidence(result, since)
        self.procs.procs['stella_b2_driver'].wait()
        self.procs.start('guide_drivers', 'stella_b2_driver', self.driver_params)
        up, _ = wait_until(lambda: 'connected to the B2' in self.procs.log_text(
            'stella_b2_driver'), self.RESTART_DEADLINE_S, interval_s=0.1)
        if not up:
            result.note = 'the restarted driver did not connect'
            result.evidence['driver restarted'] = False

    def _handle_released(self, result, since):
        self.probe.grip(False)
        self._time_to_rest(result, since)
        self._evidence(result, since)
        self._hold(since)
        for _ in range(3):
            self.probe.grip(True)

    def _camera_stalled(self, result, since):
        self.procs.signal('xtion_depth', signal.SIGSTOP)
        try:
            self._time_to_rest(result, since)
            self._evidence(result, since)
            self._hold(since)
        finally:
            self.procs.signal('xtion_depth', signal.SIGCONT)

    def _stale_commands(self, result, since):
        self.procs.signal('random_guidance', signal.SIGSTOP)
        self.probe.stale = True
        try:
            self._time_to_rest(result, since)
            self._evidence(result, since, only='stella_b2_driver')
            self._hold(since)
        finally:
            self.probe.stale = False
            self.procs.signal('random_guidance', signal.SIGCONT)
        self._evidence(result, since, only='random_guidance')

    def run(self, log=print):
        """Inject the faults in turn until the time is up; return their results."""
        cfg, results = self.config, []
        end = self.t0 + cfg.minutes * 60.0
        next_fault, next_sample = self.t0 + cfg.fault_period_s, self.t0
        while time.monotonic() < end and self.procs.alive():
            now = time.monotonic()
            if now >= next_sample:
                self.sample_memory()
                next_sample = now + cfg.sample_period_s
            if now >= next_fault and now + 15.0 < end:
                name = FAULTS[len(results) % len(FAULTS)]
                going, _ = wait_until(lambda: moving(self.b2), 60.0, interval_s=0.02)
                if going:
                    results.append(self.inject(name))
                else:
                    results.append(FaultResult(name, now - self.t0, self.bounds[name],
                                               note='the base did not move within 60 s'))
                r = results[-1]
                log(f'soak: {r.name} at {r.at_s:.0f} s: stop {r.stop_s} s '
                    f'(bound {r.bound_s} s), {r.evidence} {r.note}'.rstrip())
                next_fault = max(next_fault + cfg.fault_period_s, time.monotonic() + 5.0)
            time.sleep(0.2)
        return results


STOP_ORDER = ('random_guidance', 'bag_recorder', 'participant', 'xtion_depth', 'omega7_spring',
              'stella_b2_driver')
"""Guidance first (it sends a stop), then the recorder (it closes its bag), then the rest."""


def start_session(config: SoakConfig, bag, b2, procs: Processes, log=print):
    """Start the drivers (B2 on b2's pty), participant and recorder, then random guidance."""
    driver = {'port': b2.port, 'reconnect_min_s': 0.2, 'reconnect_max_s': 0.5}
    for package, name, params in session_nodes(str(bag), config.seed, 0, 'mcap', driver):
        procs.start(package, name, params)
    if not wait_until_recording(120.0, log, alive=procs.alive):
        raise RuntimeError('the session did not start recording within 120 s; logs in '
                           f'{procs.logs}')
    episodes = int(config.minutes * 60.0 / config.episode_min_s) + 10
    guidance = guidance_params(config.seed, 0, episodes, config.episode_min_s,
                               config.episode_max_s, config.rest_s)
    procs.start('guide_collect', 'random_guidance',
                {**guidance, 'sensor_timeout_s': config.sensor_timeout_s})
    return driver


def end_between_episodes(probe: Probe, deadline_s):
    """Wait until no episode is in progress (the last event is not a START)."""
    from guide_msgs.msg import EpisodeEvent

    def between():
        events = probe.episode_events()
        return bool(events) and events[-1][1] != EpisodeEvent.START
    return wait_until(between, deadline_s, interval_s=0.1)[0] is not None


def check_bag(bag, events):
    """Read the bag back: every START is a read episode or one skipped as aborted."""
    from guide_common.dataset import Report, read_bag
    from guide_msgs.msg import EpisodeEvent

    report = Report()
    read = sum(1 for _ in read_bag(bag, depth_transform=False, report=report))
    starts = sum(1 for e in events if e[1] == EpisodeEvent.START)
    aborts = sum(1 for e in events if e[1] == EpisodeEvent.ABORT)
    skipped = [why for _, _, why in report.skipped]
    other = [why for why in skipped if 'aborted' not in why]
    return {'started': starts, 'read': read, 'aborted': aborts, 'skipped': len(skipped),
            'other_skips': other,
            'complete': read + len(skipped) == starts and not other and len(skipped) == aborts}


def memory_table(rss, warmup_s, limit_mb):
    """Per process instance: samples, baseline, growth and slope after the warm-up."""
    rows = []
    for key, samples in sorted(rss.items()):
        g = rss_growth(samples, warmup_s)
        rows.append({'process': key, 'samples': len(samples),
                     'baseline_mb': None if g is None else round(g[0], 1),
                     'growth_mb': None if g is None else round(g[1], 2),
                     'slope_mb_per_min': None if g is None else round(g[2], 3),
                     'covered_s': None if g is None else round(g[3]),
                     'flat': g is None or g[1] <= limit_mb})
    return rows


def summary_markdown(config, results, memory, bag, wall_s, passed):
    """Return the soak's page (docs/results/soak.md), written by the run it describes."""
    from guide_eval import results_page

    load = ', '.join(f'{x:.1f}' for x in os.getloadavg())
    header = '\n'.join([
        f'- commit: {results_page.commit(pathlib.Path.cwd())}',
        f'- machine: {results_page.machine()}',
        f'- date: {time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}',
        f'- command: `scripts/soak.py --minutes {config.minutes:g}`',
        f'- load average at the end: {load}'])
    lines = [
        f'{wall_s / 60.0:.1f} min of session; a fault every {config.fault_period_s:g} s (held '
        f'{config.hold_s:g} s) in the order {", ".join(FAULTS)}. Stop times are from the '
        "injection to the simulated controller's motors at rest (guide_eval/soak.py says what "
        'each bound allows for).',
        '', f'**Verdict: {"passed" if passed else "FAILED"}.**', '',
        '## Faults', '',
        '| # | fault | at (s) | to rest (s) | bound (s) | evidence | passed |',
        '| --- | --- | --- | --- | --- | --- | --- |']
    for i, r in enumerate(results):
        ev = '; '.join(f'{k}: {"seen" if v else "MISSING"}' for k, v in r.evidence.items())
        stop = '—' if r.stop_s is None else f'{r.stop_s:.3f}'
        lines.append(f'| {i + 1} | {r.name} | {r.at_s:.0f} | {stop} | {r.bound_s:.2f} | '
                     f'{ev}{" " + r.note if r.note else ""} | {"yes" if r.passed else "NO"} |')
    lines.append('')
    for name in FAULTS:
        times = [r.stop_s for r in results if r.name == name and r.stop_s is not None]
        if times:
            lines.append(f'- {name}: {len(times)} times, to rest median '
                         f'{np.median(times):.3f} s, worst {max(times):.3f} s.')
    lines += ['', '## Memory', '',
              f'RSS of every process, sampled every {config.sample_period_s:g} s; growth is the '
              f'largest sample after its first {config.warmup_s:.0f} s minus the first (at most '
              f'{config.rss_growth_mb:g} MB), slope the least-squares fit. A restarted driver '
              'is a new instance (#n).', '',
              '| process | samples | baseline (MB) | growth (MB) | slope (MB/min) | covered (s) '
              '| flat |', '| --- | --- | --- | --- | --- | --- | --- |']
    for m in memory:
        lines.append(f'| {m["process"]} | {m["samples"]} | {m["baseline_mb"]} | '
                     f'{m["growth_mb"]} | {m["slope_mb_per_min"]} | {m["covered_s"]} | '
                     f'{"yes" if m["flat"] else "NO"} |')
    lines += ['', '## The bag', '',
              f'Episodes started {bag["started"]}, read back whole {bag["read"]}, aborted by a '
              f'fault {bag["aborted"]} (the reader skipped {bag["skipped"]}, each as aborted). '
              f'Complete: {"yes" if bag["complete"] else "NO"}.']
    lines += [f'- other skip: {why}' for why in bag['other_skips']]
    return results_page.page('Soak: a live data-collection session with injected faults',
                             header, '\n'.join(lines))


def run(config: SoakConfig, work: pathlib.Path, log=print):
    """Run the soak in work/ (bag and logs); return (results, memory, bag, wall_s, codes)."""
    from guide_drivers.stella_b2.sim_controller import SimB2Controller

    logs = work / 'logs'
    logs.mkdir(parents=True, exist_ok=True)
    bag = work / 'session'
    procs = Processes(logs)
    with SimB2Controller(link_path=str(work / 'stella_b2')) as b2:
        probe = Probe()
        try:
            driver = start_session(config, bag, b2, procs, log)
            soak = Soak(config, b2, probe, procs, driver)
            results = soak.run(log)
            wall_s = time.monotonic() - soak.t0
            if not procs.alive():
                dead = [n for n, p in procs.procs.items() if p.poll() is not None]
                log(f'soak: stopped early, exited: {", ".join(dead)}')
            end_between_episodes(probe, config.episode_max_s + 15.0)
        finally:
            codes = procs.stop_all(STOP_ORDER)
            events = probe.episode_events()
            probe.close()
    memory = memory_table(soak.rss, config.warmup_s, config.rss_growth_mb)
    return results, memory, check_bag(bag, events), wall_s, codes


def verdict(config, results, memory, bag, wall_s, codes):
    """Return whether the soak passed.

    It did when the whole time ran, each fault kind came and every one passed, memory
    stayed flat, the recorder closed its bag (exit 0) and the bag is complete.
    """
    return (wall_s >= config.minutes * 60.0 - 20.0
            and {r.name for r in results} == set(FAULTS)
            and all(r.passed for r in results) and all(m['flat'] for m in memory)
            and codes.get('bag_recorder') == 0 and bag['complete'])


def figures(config, results, memory, bag, wall_s, passed):
    """Return the figures of the one JSON line."""
    worst = {name: max((r.stop_s for r in results if r.name == name and r.stop_s is not None),
                       default=None) for name in FAULTS}
    growth = [m['growth_mb'] for m in memory if m['growth_mb'] is not None]
    slopes = [m['slope_mb_per_min'] for m in memory if m['slope_mb_per_min'] is not None]
    return {'soak_minutes': round(wall_s / 60.0, 2), 'faults': len(results),
            'faults_passed': sum(r.passed for r in results), 'worst_stop_s': worst,
            'bounds_s': config.bounds_s(), 'rss_growth_mb_max': max(growth, default=None),
            'rss_slope_mb_per_min_max': max(slopes, default=None),
            'episodes_started': bag['started'], 'episodes_read': bag['read'],
            'episodes_aborted': bag['aborted'], 'bag_complete': bag['complete'],
            'fault_log': [{'fault': r.name, 'at_s': round(r.at_s, 1), 'stop_s': r.stop_s,
                           'bound_s': r.bound_s, 'evidence': r.evidence, 'note': r.note}
                          for r in results],
            'passed': passed}


def main(argv=None):
    import argparse
    import json
    import sys
    import tempfile

    defaults = SoakConfig()
    parser = argparse.ArgumentParser(
        prog='soak', description='A live data-collection session with faults injected in '
        'turn (driver killed, handle released, camera stalled, stale commands); writes its '
        'summary page and ends with one JSON line. Exit 0 when every check held.',
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument('--minutes', type=float, default=defaults.minutes,
                        help='session time after the recorder is ready, min')
    parser.add_argument('--fault-period-s', type=float, default=defaults.fault_period_s,
                        help='time between faults, s')
    parser.add_argument('--hold-s', type=float, default=defaults.hold_s,
                        help='how long a released handle or a stalled process stays so, s')
    parser.add_argument('--episode-min-s', type=float, default=defaults.episode_min_s)
    parser.add_argument('--episode-max-s', type=float, default=defaults.episode_max_s)
    parser.add_argument('--warmup-s', type=float, default=defaults.warmup_s,
                        help='RSS growth is judged after this much of each process, s')
    parser.add_argument('--seed', type=int, default=defaults.seed)
    parser.add_argument('--out', default='docs/results/soak.md',
                        help="the summary page to write ('' : none)")
    parser.add_argument('--work', default='',
                        help='folder for the bag and the logs (default: a new temporary one)')
    args = parser.parse_args(argv)
    for name in ('minutes', 'fault_period_s', 'hold_s', 'episode_min_s'):
        if not getattr(args, name) > 0:
            parser.error(f'--{name.replace("_", "-")} must be positive')
    domain = os.environ.get('ROS_DOMAIN_ID', '0')
    if not (domain.isdigit() and int(domain) <= 232):
        parser.error(f'ROS_DOMAIN_ID must be 0 to 232 (the ports of Fast DDS), not {domain!r}')
    if args.hold_s <= defaults.sensor_timeout_s:
        parser.error(f'--hold-s must be longer than the sensor timeout '
                     f'({defaults.sensor_timeout_s} s), or a stalled camera is not noticed')
    config = dataclasses.replace(defaults, minutes=args.minutes,
                                 fault_period_s=args.fault_period_s, hold_s=args.hold_s,
                                 episode_min_s=args.episode_min_s,
                                 episode_max_s=args.episode_max_s, warmup_s=args.warmup_s,
                                 seed=args.seed)
    work = pathlib.Path(args.work or tempfile.mkdtemp(prefix='guide-soak-'))
    if (work / 'session').exists():
        parser.error(f'{work}/session exists; give a new --work folder')
    results, memory, bag, wall_s, codes = run(config, work)
    passed = verdict(config, results, memory, bag, wall_s, codes)
    if args.out:
        pathlib.Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        pathlib.Path(args.out).write_text(
            summary_markdown(config, results, memory, bag, wall_s, passed))
    print(f'soak: bag and logs in {work}; exit codes {codes}')
    print(json.dumps(figures(config, results, memory, bag, wall_s, passed)))
    sys.exit(0 if passed else 1)
