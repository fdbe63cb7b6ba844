"""The documents that name the session topics say what bag_layout says, word for word."""

import pathlib
import re

from guide_common import bag_layout

ROOT = pathlib.Path(__file__).resolve().parent.parent


def test_bags_readme_table_is_the_layout():
    text = (ROOT / 'bags' / 'README.md').read_text()
    rows = dict(re.findall(r'^\| `(/[\w/]+)` \| ([\w/]+) \|', text, re.M))
    assert rows == bag_layout.TOPICS


def test_record_commands_in_the_docs_are_the_layouts():
    command = bag_layout.record_command()
    for doc in ('README.md', 'bags/README.md'):
        text = (ROOT / doc).read_text()
        found = re.findall(r'ros2 bag record[^\n`]*(?:\\\n[^\n`]*)*', text)
        assert found, f'{doc} shows no record command'
        for f in found:
            assert ' '.join(f.replace('\\\n', ' ').split()) == command, (doc, f)
