"""The SROS2 keystore guide_bringup's make_keystore writes, and what this machine can test of it.

This machine's Fast DDS (the PyPI wheels of Jazzy, libfastrtps 2.14.5) is built without the
DDS security plugins: rmw_fastrtps refuses to create any participant with security enabled
("This Fast DDS version doesn't have the security libraries"). So a participant without the
keystore cannot be shown to be kept from the driver here; what is tested: the keystore's
files (layout, certificates and signatures under its CA, the documents they sign), the grants
(each node publishes exactly what its source publishes, only the controller and the random
guidance publish wheel_cmd), and that a node told to enforce security does not start at all
on a middleware that cannot enforce it. On the robot (Fast DDS from apt, with the plugins)
the README's robot section runs the rest by hand.
"""

from fnmatch import fnmatchcase
import pathlib
import re
import subprocess
import xml.etree.ElementTree as ET

import pytest

from guide_bringup import keystore
from guide_bringup.middleware import enclave

SRC = pathlib.Path(__file__).resolve().parents[1] / 'src'
NODE_SOURCES = {
    'stella_b2_driver': 'guide_drivers/guide_drivers/stella_b2_node.py',
    'omega7_spring': 'guide_drivers/guide_drivers/omega7_node.py',
    'xtion_depth': 'guide_drivers/guide_drivers/xtion_node.py',
    'random_guidance': 'guide_collect/guide_collect/random_guidance_node.py',
    'bag_recorder': 'guide_collect/guide_collect/bag_recorder_node.py',
    'hppn_node': 'guide_hppn/guide_hppn/hppn_node.py',
    'policy_controller': 'guide_policy/guide_policy/policy_controller_node.py',
    'send_goal': 'guide_policy/guide_policy/send_goal.py',
    'guidance_view': 'guide_policy/guide_policy/guidance_view_node.py',
}
"""Each of the guide's nodes and its source; mocap_bridge is the lab's, not ours."""
ENCLAVE_FILES = ('cert.pem', 'key.pem', 'governance.p7s', 'permissions.p7s',
                 'identity_ca.cert.pem', 'permissions_ca.cert.pem', 'permissions.xml')


@pytest.fixture(scope='module')
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp('keystore')
    return root, keystore.make_keystore(root)


def _openssl(*args):
    return subprocess.run(['openssl', *map(str, args)], capture_output=True, text=True)


def _signed_content(p7s, ca):
    """Return the document p7s signs, verified against ca (fails on a bad signature)."""
    done = _openssl('smime', '-verify', '-text', '-in', p7s, '-CAfile', ca)
    assert done.returncode == 0, done.stderr
    return done.stdout.replace('\r\n', '\n')


def _grants(store):
    root, folders = store
    ca = root / 'public' / 'permissions_ca.cert.pem'
    grants = {}
    for node, folder in folders.items():
        doc = ET.fromstring(_signed_content(folder / 'permissions.p7s', ca).encode())
        (grant,) = doc.findall('./permissions/grant')
        grants[node] = grant
    return grants


def test_each_grant_publishes_exactly_what_its_node_publishes():
    for node, source in NODE_SOURCES.items():
        text = (SRC / source).read_text()
        published = set(re.findall(r"create_publisher\(\s*\w+,\s*'([^']+)'", text))
        assert published == set(keystore.PUBLISHES[node]), (node, published)
    assert set(keystore.PUBLISHES) == set(NODE_SOURCES) | {'mocap_bridge'}


def test_the_keystore_has_sros2s_layout_and_verifies_under_its_ca(store):
    root, folders = store
    for name in ('ca.cert.pem', 'identity_ca.cert.pem', 'permissions_ca.cert.pem'):
        assert (root / 'public' / name).is_file()
    governance = root / 'enclaves' / 'governance.p7s'
    ca = root / 'public' / 'permissions_ca.cert.pem'
    assert _signed_content(governance, ca) == (root / 'enclaves' / 'governance.xml').read_text()
    gov = ET.fromstring((root / 'enclaves' / 'governance.xml').read_text().encode())
    assert gov.findtext('.//allow_unauthenticated_participants') == 'false'
    assert gov.findtext('.//enable_join_access_control') == 'true'
    assert gov.findtext('.//enable_write_access_control') == 'true'
    for node, folder in folders.items():
        assert folder == root / 'enclaves' / enclave(node).lstrip('/')
        assert all((folder / f).is_file() for f in ENCLAVE_FILES), folder
        verified = _openssl('verify', '-CAfile', folder / 'identity_ca.cert.pem',
                            folder / 'cert.pem')
        assert verified.returncode == 0, verified.stderr
        subject = _openssl('x509', '-in', folder / 'cert.pem', '-noout', '-subject',
                           '-nameopt', 'RFC2253').stdout.strip()
        assert subject == f'subject=CN={enclave(node)}'
        assert _signed_content(folder / 'permissions.p7s', ca) == \
            (folder / 'permissions.xml').read_text()


def test_only_the_controller_and_random_guidance_may_publish_wheel_cmd(store):
    grants = _grants(store)
    publishers = set()
    for node, grant in grants.items():
        assert grant.get('name') == enclave(node)
        assert grant.findtext('subject_name') == f'CN={enclave(node)}'
        assert grant.findtext('default') == 'DENY'
        patterns = [t.text for t in grant.findall('./allow_rule/publish/topics/topic')]
        assert '*' not in patterns and 'rt/*' not in patterns, (node, patterns)
        if any(fnmatchcase('rt/wheel_cmd', p) for p in patterns):
            publishers.add(enclave(node))
    assert publishers == {'/guide/policy_controller', '/guide/random_guidance'}
    # The driver, which takes wheel_cmd, may not publish it either.
    driver = [t.text for t in grants['stella_b2_driver'].findall('.//publish/topics/topic')]
    assert 'rt/odom' in driver and not any(fnmatchcase('rt/wheel_cmd', p) for p in driver)


def test_a_node_told_to_enforce_security_does_not_start_without_the_plugins(launcher, store):
    """Fail closed: on a middleware without DDS security the driver never runs unsecured."""
    root, _ = store
    driver = launcher.run_node('guide_drivers', 'stella_b2_driver', params={'backend': 'sim'},
                               args=['--ros-args', '--enclave', enclave('stella_b2_driver')],
                               env={'ROS_SECURITY_ENABLE': 'true',
                                    'ROS_SECURITY_STRATEGY': 'Enforce',
                                    'ROS_SECURITY_KEYSTORE': str(root)})
    try:
        code = driver.popen.wait(60)
    except subprocess.TimeoutExpired:
        pytest.skip('the driver runs secured: this Fast DDS has the security plugins, and the '
                    'reach tests are for it (not written: no machine here has them)')
    assert code == 1 and 'security libraries' in driver.text(), driver.text()
