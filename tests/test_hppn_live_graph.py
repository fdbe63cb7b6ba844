"""hppn_node in the live graph: it steps on what the drivers and the participant publish."""

from nav_msgs.msg import Path

from guide_msgs.msg import HppnState


def test_hppn_node_runs_on_the_live_drivers_topics(launcher, probe, tiny_models):
    states = probe.record(HppnState, 'hppn/state')
    probe.record(Path, 'hppn/predicted_path')
    nodes = [
        ('guide_drivers', 'stella_b2_driver', {'backend': 'sim'}),
        ('guide_drivers', 'omega7_spring', {'backend': 'sim', 'haptic_rate_hz': 500.0}),
        ('guide_drivers', 'xtion_depth', {'backend': 'sim'}),
        ('guide_sim', 'participant', {'participant_index': 2}),
        ('guide_hppn', 'hppn_node', {'hppn_checkpoint': str(tiny_models['hppn']),
                                     'vae_checkpoint': str(tiny_models['vae'])}),
    ]
    procs = {name: launcher.run_node(pkg, name, params=params) for pkg, name, params in nodes}
    procs['hppn_node'].wait_line('stepping every')
    guidance = launcher.run_node('guide_collect', 'random_guidance', params={
        'participant_index': 2, 'episodes': 1, 'episode_min_s': 6.0, 'episode_max_s': 7.0,
        'rest_s': 0.5, 'settle_s': 1.0})
    # Whether the START reached hppn_node depends on discovery timing; stepping on fresh
    # inputs from the live topics does not.
    fresh = probe.wait_message('hppn/state', lambda m: m.step >= 8 and not m.depth_stale
                               and not m.force_stale, after=len(states))
    assert fresh.human_x_m < 0.0
    assert abs(fresh.robot_x_m) + abs(fresh.robot_y_m) > 0.05, 'the robot part saw it move'
    probe.wait_message('hppn/predicted_path', lambda m: len(m.poses) == 8)
    assert guidance.popen.wait(120) == 0
