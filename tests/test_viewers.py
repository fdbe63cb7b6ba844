"""What a ROS user opens to watch a session: the RViz2 configuration and the Foxglove layout.

Every topic they name is published by a node of the workspace and documented in
docs/topic-graph.md; their fixed frame is the HPPN's episode frame, the frame
guidance_view and hppn_node publish in; guidance_view, the node that draws for them,
turns an HPPN state and a handle force into the poses and markers they show, over DDS.
"""

import json
import math
import re

from geometry_msgs.msg import PoseStamped, WrenchStamped
import pytest
from visualization_msgs.msg import MarkerArray
import yaml

from guide_common import robot_description
from guide_msgs.msg import HppnState
from helpers import launch_stand_in
from helpers.procs import INSTALL, REPO, wait_for

SHARE = INSTALL / 'guide_bringup' / 'share' / 'guide_bringup'
RVIZ = SHARE / 'rviz' / 'guidance.rviz'
FOXGLOVE = SHARE / 'foxglove' / 'guidance.json'
EPISODE_FRAME = 'hppn_episode'


def rviz_topics(config):
    found = []

    def walk(item):
        if isinstance(item, dict):
            topic = item.get('Topic')
            if isinstance(topic, dict) and 'Value' in topic:
                found.append(topic['Value'])
            for value in item.values():
                walk(value)
        elif isinstance(item, list):
            for value in item:
                walk(value)
    walk(config)
    return found


def foxglove_topics(layout):
    """Topics of the 3D panel, plots (the message path's topic), image, raw and diagnostics."""
    found = []
    for panel in layout['configById'].values():
        found += list(panel.get('topics', {}))
        found += [p['value'].split('.')[0] for p in panel.get('paths', [])]
        found += [panel[k] for k in ('topicPath', 'topicToRender') if k in panel]
        if 'imageMode' in panel:
            found.append(panel['imageMode']['imageTopic'])
    return found


def published_topics():
    """Every topic a node of src/ creates a publisher for, as a global name."""
    names = set()
    for path in (REPO / 'src').glob('*/guide_*/**/*.py'):
        for topic in re.findall(r"create_publisher\(\s*\w+,\s*'([^']+)'", path.read_text()):
            names.add('/' + topic.lstrip('/'))
    return names


def documented_topics():
    text = (REPO / 'docs' / 'topic-graph.md').read_text()
    return {'/' + t.lstrip('/') for t in re.findall(r'`(/?[a-z_]+(?:/[a-z_]+)*)`', text)}


@pytest.fixture(scope='module')
def configs():
    return yaml.safe_load(RVIZ.read_text()), json.loads(FOXGLOVE.read_text())


def test_every_topic_the_viewers_name_is_published_and_documented(configs):
    rviz, fox = configs
    named = set(rviz_topics(rviz)) | set(foxglove_topics(fox))
    assert {'/guidance/goal', '/hppn/predicted_path', '/view/markers', '/handle/force'} <= named
    assert not named - published_topics(), 'named, but no node publishes them'
    assert not named - documented_topics(), 'named, but not in docs/topic-graph.md'


def test_both_viewers_show_the_episode_frame_the_nodes_publish_in(configs):
    from guide_hppn.hppn_node import PARAMETERS as HPPN
    from guide_policy.guidance_view_node import PARAMETERS as VIEW

    rviz, fox = configs
    assert rviz['Visualization Manager']['Global Options']['Fixed Frame'] == EPISODE_FRAME
    assert fox['configById']['3D!guidance']['followTf'] == EPISODE_FRAME
    defaults = {p.name: p.default for p in (*HPPN, *VIEW)}
    assert defaults['episode_frame'] == EPISODE_FRAME == defaults['frame_id']


def test_view_true_starts_the_guidance_view_with_its_config(monkeypatch):
    launch_stand_in.install(monkeypatch)
    description = launch_stand_in.load(SHARE / 'launch' / 'guidance.launch.py')
    values = launch_stand_in.defaults(description)
    names = [n.kwargs['name'] for n in launch_stand_in.resolve(description, values)]
    assert 'guidance_view' not in names
    nodes = launch_stand_in.resolve(description, dict(values, view='true'))
    (view,) = [n for n in nodes if n.kwargs['name'] == 'guidance_view']
    assert view.kwargs['executable'] == 'guidance_view'
    assert str(view.kwargs['parameters'][0]).endswith('guide_policy/config/guidance_view.yaml')


def test_guidance_view_draws_the_robot_the_person_and_the_push(launcher, probe):
    poses = {t: probe.record(PoseStamped, t) for t in ('view/robot', 'view/person')}
    markers = probe.record(MarkerArray, 'view/markers')
    launcher.run_node('guide_policy', 'guidance_view').wait_line('drawing the guidance')
    force_pub = probe.publisher(WrenchStamped, 'handle/force')
    state_pub = probe.publisher(HppnState, 'hppn/state')
    probe.wait_subscribers(force_pub)
    probe.wait_subscribers(state_pub)
    push = WrenchStamped()
    push.wrench.force.x, push.wrench.force.y = 4.0, 0.0

    def has_arrow(m):
        return any(k.ns == 'force' for k in m.markers)
    # Facing +y at (1, 2), the person 0.8 m behind: at (1, 1.2). The force is sent until the
    # view has it (a state drawn before it has no arrow).
    state = HppnState(robot_x_m=1.0, robot_y_m=2.0, robot_theta_rad=math.pi / 2,
                      human_x_m=-0.8, human_y_m=0.0, human_theta_rad=0.0)
    state.header.frame_id = 'base_link'

    def drawn():
        force_pub.publish(push)
        state_pub.publish(state)
        return next((m for m in list(markers) if has_arrow(m)), None)

    drawn_markers = wait_for(drawn, 60.0, interval_s=0.25, what='markers with the force arrow')
    robot = probe.wait_message('view/robot')
    person = probe.wait_message('view/person')
    for msg in (robot, person, *drawn_markers.markers):
        assert msg.header.frame_id == EPISODE_FRAME
    assert (robot.pose.position.x, robot.pose.position.y) == pytest.approx((1.0, 2.0))
    assert (person.pose.position.x, person.pose.position.y) == pytest.approx((1.0, 1.2))
    (arrow,) = [m for m in drawn_markers.markers if m.ns == 'force']
    start, end = arrow.points
    # The handle sits behind the robot (toward -y here); a 4 N forward push points along +y.
    handle_x_m = robot_description.HANDLE_MOUNT_XYZ_M[0]
    assert (start.x, start.y) == pytest.approx((1.0, 2.0 + handle_x_m))
    assert (end.x - start.x, end.y - start.y) == pytest.approx((0.0, 4.0 * 0.05))
    assert poses['view/robot'] and poses['view/person']
