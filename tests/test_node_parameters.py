"""Every node refuses a bad parameter file at start: exit 1, one line, nothing opened.

The installed executables get a YAML file (--ros-args --params-file) with values outside
their ranges, a wrong type, a typo'd name or a file that is not there. Each must print
exactly one line, naming the parameter and the values it allows, and exit 1 before it
opens a device, a port, a pty, a checkpoint or a bag: with the simulated backends a start
would print its 'open' line first, and the bag folder would exist. The rules themselves are
unit tested in src/guide_common/test/test_params.py; tests/test_config.py runs every
config YAML through them. All nodes start at once (a start costs 2-4 s here).
"""

import pytest
import yaml

from helpers.procs import wait_for

CASES = {
    'stella_b2_driver': ('guide_drivers', {'backend': 'sim', 'gear_ratio': -13.71,
                                           'stop_mode': 4},
                         ['gear_ratio must be a finite number in (0, 1000] (got -13.71)',
                          'stop_mode must be one of 1, 2, 3 (got 4)']),
    'omega7_spring': ('guide_drivers', {'backend': 'sim', 'k_npm': 0.0, 'max_force_n': 40.0,
                                        'haptic_rate_hz': 'fast'},
                      ['k_npm must be a finite number in (0, 5000] N/m (got 0.0)',
                       'max_force_n must be a finite number in (0, 12] N (got 40.0)',
                       "haptic_rate_hz must be a finite number in [100, 4000] Hz (got 'fast')"]),
    'xtion_depth': ('guide_drivers', {'backend': 'sim', 'rate_hz': 60.0, 'rate_hx': 4.0},
                    ['rate_hz must be a finite number in (0, 30] Hz (got 60.0)',
                     'rate_hx is not a parameter of xtion_depth (did you mean rate_hz?)']),
    'hppn_node': ('guide_hppn', {'hppn_checkpoint': 'no/such/hppn.pt', 'stale_steps': 0},
                  ["hppn_checkpoint must be an existing file (got 'no/such/hppn.pt')",
                   'stale_steps must be an integer in [1, 1000] (got 0)']),
    'policy_controller': ('guide_policy', {'policy_checkpoint': 'no/such/policy.pt',
                                           'max_steps': 0},
                          ["policy_checkpoint must be an existing file (got "
                           "'no/such/policy.pt')",
                           'max_steps must be an integer in [1, 1000000] (got 0)']),
    'bag_recorder': ('guide_collect', {'storage': 'zip'},
                     ["storage must be one of 'mcap', 'sqlite3' (got 'zip')"]),
    'random_guidance': ('guide_collect', {'wheel_max_radps': 8.0, 'episodes': 2.5},
                        ['episodes must be an integer in [1, 1000000] (got 2.5)',
                         'wheel_max_radps must be a finite number in (0, 5] rad/s (got 8.0)']),
    'guidance_view': ('guide_policy', {'frame_id': '/hppn episode', 'force_scale_m_per_n': -1.0},
                      ["frame_id must be a frame id (not empty, no spaces, no leading '/') "
                       "(got '/hppn episode')",
                       'force_scale_m_per_n must be a finite number in (0, 1] m/N (got -1.0)']),
    'participant': ('guide_sim', {'rate_hz': 0.0},
                    ['rate_hz must be a finite number in [1, 1000] Hz (got 0.0)']),
    'virtual_human': ('guide_sim', {'depth_output': 'video', 'start_relative_pose': [0.0, 1.0]},
                      ["depth_output must be one of 'image', 'latent', 'both' (got 'video')",
                       'start_relative_pose must be a list of 3 finite numbers (got [0.0, 1.0])']),
}
def params_file(tmp_path, node, values):
    path = tmp_path / f'{node}.yaml'
    path.write_text(yaml.safe_dump({node: {'ros__parameters': values}}))
    return path


def test_every_node_refuses_a_bad_parameter_file_with_one_line_and_opens_nothing(
        launcher, tmp_path):
    bag = tmp_path / 'bag'
    empty = tmp_path / 'empty.pt'      # exists, so only the named problems are reported; a
    empty.write_bytes(b'')             # node that loaded it would fail on it instead
    given = {'bag_recorder': {'path': str(bag)}, 'hppn_node': {'vae_checkpoint': str(empty)},
             'policy_controller': {'hppn_checkpoint': str(empty)},
             'virtual_human': {'hppn_checkpoint': str(empty)}}
    procs = {}
    for node, (package, values, _) in CASES.items():
        values = {**values, **given.get(node, {})}
        procs[node] = launcher.run_node(package, node, args=[
            '--ros-args', '--params-file', str(params_file(tmp_path, node, values))])
    wrong = []
    for node, proc in procs.items():
        code = wait_for(lambda proc=proc: proc.popen.poll() is not None, 120,
                        what=f'{node} to exit') and proc.popen.returncode
        proc.stop()
        lines = [ln for ln in proc.output() if ln.strip()]
        want = f'[FATAL] ParameterError: invalid {node} parameters: ' + '; '.join(CASES[node][2])
        if code != 1 or lines != [want]:
            wrong.append(f'{node}: exit {code}, printed {lines!r}; want exit 1 and [{want!r}]')
    assert not wrong, '\n'.join(wrong)
    assert not bag.exists(), 'bag_recorder created its bag before refusing'


@pytest.mark.parametrize('content, needle', [
    ('bag_recorder:\n  ros__parameters:\n    path: [1,\n', 'cannot read parameter file'),
    ('- just\n- a list\n', 'is not a map of node names to {ros__parameters: {name: value}}'),
])
def test_an_unreadable_parameter_file_is_one_line_before_rcl_parses_it(launcher, tmp_path,
                                                                       content, needle):
    path = tmp_path / 'bad.yaml'
    path.write_text(content)
    proc = launcher.run_node('guide_collect', 'bag_recorder',
                             args=['--ros-args', '--params-file', str(path)])
    assert proc.popen.wait(60) == 1
    proc.stop()
    lines = [ln for ln in proc.output() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0] and str(path) in lines[0], lines
