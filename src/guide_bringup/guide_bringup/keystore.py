"""make_keystore: the guide's SROS2 keystore, built with openssl, one enclave per node.

`ros2 run guide_bringup make_keystore ~/guide_keystore` writes the layout that
`ros2 security create_keystore` and `create_enclave` make (public/, private/, enclaves/ with
governance.xml/.p7s, and per enclave cert.pem, key.pem, identity_ca.cert.pem,
permissions_ca.cert.pem, governance.p7s, permissions.xml/.p7s), reusing the CA of a keystore
that `ros2 security create_keystore` already made. The permissions are not create_enclave's
(which let every enclave publish every topic): each node's grant publishes exactly the topics
its source publishes (PUBLISHES, from docs/topic-graph.md; tests/test_keystore.py checks it
against the nodes' create_publisher calls), so only /guide/policy_controller and
/guide/random_guidance may publish wheel_cmd; every enclave may subscribe to any topic (reading
drives nothing). Nodes join only with a certificate of this CA (governance: no
unauthenticated participants, join and write access control on, discovery and data
encrypted).
"""

import argparse
import datetime
import os
import pathlib
import subprocess
import sys
from xml.sax.saxutils import escape

from guide_bringup.middleware import enclave

PUBLISHES = {
    'stella_b2_driver': ('odom', 'robot_motion', '/diagnostics'),
    'omega7_spring': ('handle/force', 'handle/position', 'handle/force_fast', 'handle/grip',
                      '/diagnostics'),
    'xtion_depth': ('camera/depth/image_raw', 'camera/depth/camera_info',
                    'camera/depth/image_raw/compressedDepth', '/diagnostics'),
    'random_guidance': ('wheel_cmd', 'episode', '/diagnostics'),
    'bag_recorder': ('/diagnostics',),
    'hppn_node': ('hppn/state', 'hppn/response', 'hppn/predicted_path', '/diagnostics'),
    'policy_controller': ('wheel_cmd', 'episode', '/diagnostics', 'guidance/goal'),
    'guidance_view': ('view/robot', 'view/person', 'view/markers'),
    'send_goal': ('goal_path',),
    'mocap_bridge': ('mocap/robot', 'mocap/human'),
}
"""ROS topics each node publishes (in namespace /). mocap_bridge is the lab's motion-capture
bridge on its own machine: with security enforced it joins only with its enclave's files."""
ROS_PUBLISHES = ('rt/rosout', 'rt/parameter_events', 'ros_discovery_info')
"""What every ROS 2 node publishes besides its own topics (its log, parameter events, and
rmw's graph information); its services' replies are rr/<node>/*."""
DOMAINS = (0, 232)
VALID_DAYS = 3650


def dds_topic(topic):
    """Return the DDS topic name of a ROS topic in namespace / ('wheel_cmd' -> 'rt/wheel_cmd')."""
    return 'rt/' + topic.lstrip('/')


def grant_publishes(node):
    """Return the DDS topics (patterns) the node's grant may publish."""
    return [dds_topic(t) for t in PUBLISHES[node]] + list(ROS_PUBLISHES) + [f'rr/{node}/*']


def _topics(tag, topics):
    inner = ''.join(f'<topic>{escape(t)}</topic>' for t in topics)
    return f'<{tag}><topics>{inner}</topics></{tag}>'


def _domains():
    low, high = DOMAINS
    return f'<domains><id_range><min>{low}</min><max>{high}</max></id_range></domains>'


def permissions_xml(node, not_before, not_after):
    """Return the permissions document of the node's enclave: its grant, default DENY."""
    name = enclave(node)
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation='
        '"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">\n'
        f'  <permissions>\n    <grant name="{escape(name)}">\n'
        f'      <subject_name>CN={escape(name)}</subject_name>\n'
        f'      <validity><not_before>{not_before}</not_before>'
        f'<not_after>{not_after}</not_after></validity>\n'
        f'      <allow_rule>{_domains()}{_topics("publish", grant_publishes(node))}'
        f'{_topics("subscribe", ["*"])}</allow_rule>\n'
        '      <default>DENY</default>\n    </grant>\n  </permissions>\n</dds>\n')


def governance_xml():
    """Return the governance document: authenticated, access-controlled, encrypted."""
    rule = ('<topic_rule><topic_expression>*</topic_expression>'
            '<enable_discovery_protection>true</enable_discovery_protection>'
            '<enable_liveliness_protection>true</enable_liveliness_protection>'
            '<enable_read_access_control>true</enable_read_access_control>'
            '<enable_write_access_control>true</enable_write_access_control>'
            '<metadata_protection_kind>ENCRYPT</metadata_protection_kind>'
            '<data_protection_kind>ENCRYPT</data_protection_kind></topic_rule>')
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation='
        '"http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">\n'
        f'  <domain_access_rules><domain_rule>{_domains()}\n'
        '    <allow_unauthenticated_participants>false</allow_unauthenticated_participants>\n'
        '    <enable_join_access_control>true</enable_join_access_control>\n'
        '    <discovery_protection_kind>ENCRYPT</discovery_protection_kind>\n'
        '    <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>\n'
        '    <rtps_protection_kind>SIGN</rtps_protection_kind>\n'
        f'    <topic_access_rules>{rule}</topic_access_rules>\n'
        '  </domain_rule></domain_access_rules>\n</dds>\n')


def _openssl(*args):
    done = subprocess.run(['openssl', *map(str, args)], capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f'openssl {" ".join(map(str, args))}: {done.stderr.strip()}')


def _ca(root):
    """Create (or reuse) the keystore's CA: one key signs identities and permissions."""
    key, cert = root / 'private' / 'ca.key.pem', root / 'public' / 'ca.cert.pem'
    for d in (key.parent, cert.parent):
        d.mkdir(parents=True, exist_ok=True)
    if not (key.exists() and cert.exists()):
        _openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', key)
        _openssl('req', '-x509', '-new', '-key', key, '-sha256', '-days', VALID_DAYS,
                 '-subj', '/CN=guide keystore CA', '-addext',
                 'basicConstraints=critical,CA:TRUE', '-out', cert)
    for role in ('identity_ca', 'permissions_ca'):
        for d, suffix in ((cert.parent, 'cert'), (key.parent, 'key')):
            link = d / f'{role}.{suffix}.pem'
            if not link.exists():
                link.symlink_to(f'ca.{suffix}.pem')
    return key, cert


def _sign(key, cert, document, out):
    _openssl('smime', '-sign', '-text', '-in', document, '-out', out, '-signer', cert,
             '-inkey', key)


def _link(path, target):
    if path.is_symlink() or path.exists():
        path.unlink()
    path.symlink_to(os.path.relpath(target, path.parent))


def _enclave(root, ca_key, ca_cert, node, validity):
    folder = root / 'enclaves' / enclave(node).lstrip('/')
    folder.mkdir(parents=True, exist_ok=True)
    key, csr = folder / 'key.pem', folder / 'req.pem'
    _openssl('ecparam', '-name', 'prime256v1', '-genkey', '-noout', '-out', key)
    subject = '/CN=' + enclave(node).replace('/', '\\/')   # openssl's -subj escapes '/'
    _openssl('req', '-new', '-key', key, '-subj', subject, '-out', csr)
    _openssl('x509', '-req', '-in', csr, '-CA', ca_cert, '-CAkey', ca_key, '-CAcreateserial',
             '-days', VALID_DAYS, '-sha256', '-out', folder / 'cert.pem')
    csr.unlink()
    (folder / 'permissions.xml').write_text(permissions_xml(node, *validity))
    _sign(ca_key, ca_cert, folder / 'permissions.xml', folder / 'permissions.p7s')
    _link(folder / 'governance.p7s', root / 'enclaves' / 'governance.p7s')
    _link(folder / 'identity_ca.cert.pem', root / 'public' / 'identity_ca.cert.pem')
    _link(folder / 'permissions_ca.cert.pem', root / 'public' / 'permissions_ca.cert.pem')
    return folder


def make_keystore(root, nodes=None):
    """Write (or complete) the keystore at root; return {node: its enclave folder}."""
    root = pathlib.Path(root)
    ca_key, ca_cert = _ca(root)
    (root / 'enclaves').mkdir(exist_ok=True)
    (root / 'enclaves' / 'governance.xml').write_text(governance_xml())
    _sign(ca_key, ca_cert, root / 'enclaves' / 'governance.xml',
          root / 'enclaves' / 'governance.p7s')
    now = datetime.datetime.now(datetime.UTC).replace(microsecond=0, tzinfo=None)
    validity = (now.isoformat(), (now + datetime.timedelta(days=VALID_DAYS)).isoformat())
    return {node: _enclave(root, ca_key, ca_cert, node, validity)
            for node in (nodes or PUBLISHES)}


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog='make_keystore', description=__doc__.split('\n\n')[0],
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
        epilog='example: ros2 run guide_bringup make_keystore ~/guide_keystore')
    parser.add_argument('keystore', help='keystore folder (created, or completed)')
    parser.add_argument('--node', action='append', choices=sorted(PUBLISHES),
                        help="only these nodes' enclaves (default: all of them)")
    args = parser.parse_args(argv)
    for node, folder in make_keystore(args.keystore, args.node).items():
        print(f'{enclave(node)}: {folder}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
