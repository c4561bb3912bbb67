"""The mutation list stays applicable: each ``find`` text occurs exactly once in its file, each
test it names exists, and docs/TESTING.md shows the list as the yaml files hold it.
(test/check_mutations.py applies the mutations; that takes minutes, so it is run by hand.)"""
from __future__ import annotations

import re

import pytest

import check_mutations as cm

MUTATIONS = cm.load()


def test_there_is_a_list():
    assert len(MUTATIONS) >= 8


@pytest.mark.parametrize('m', MUTATIONS,
                         ids=lambda m: f"{m['source']}:{m['file']}:{m['find'][:30]}")
def test_find_text_occurs_once_and_the_test_exists(m):
    path = cm.ROOT / m['file']
    assert path.is_file(), m['file']
    assert path.read_text(encoding='utf-8').count(m['find']) == 1, \
        f"{m['file']}: the find text must occur exactly once: {m['find']!r}"
    assert m['replace'] != m['find']
    test_file, _, name = m['test'].partition('::')
    source = (cm.ROOT / test_file).read_text(encoding='utf-8')
    assert re.search(rf'^def {re.escape(name.split("[")[0])}\(', source, re.M), m['test']


def test_testing_md_renders_the_list():
    current = cm.TESTING.read_text(encoding='utf-8')
    assert current == cm.testing_md_with(cm.render(MUTATIONS)), \
        'docs/TESTING.md is out of date: run python test/check_mutations.py --render'
