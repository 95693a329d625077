"""count_publications: every publish goes out once and is counted once, per topic, with
SIGINT/SIGTERM held back only while it does (and restored even when publishing fails)."""
import signal

import pytest

from cpg_node_common.publications import STOP_SIGNALS, count_publications


class FakePublisher:
    def __init__(self, topic, fail=False):
        self.topic_name, self.sent, self.fail, self.masks = topic, [], fail, []

    def publish(self, msg):
        self.masks.append(signal.pthread_sigmask(signal.SIG_BLOCK, set()))
        if self.fail:
            raise RuntimeError('publisher gone')
        self.sent.append(msg)


class FakeNode:
    def __init__(self, publishers):
        self.publishers = publishers


def test_counts_per_topic_and_holds_the_stop_signals_while_publishing():
    a, b = FakePublisher('/a'), FakePublisher('/b')
    counts = count_publications(FakeNode([a, b]))
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    for i in range(3):
        a.publish(i)
    b.publish('x')
    assert counts == {'/a': 3, '/b': 1} and a.sent == [0, 1, 2] and b.sent == ['x']
    assert all(STOP_SIGNALS <= m for m in a.masks + b.masks)
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before


def test_a_failed_publish_is_not_counted_and_the_mask_is_restored():
    bad = FakePublisher('/bad', fail=True)
    counts = count_publications(FakeNode([bad]))
    before = signal.pthread_sigmask(signal.SIG_BLOCK, set())
    with pytest.raises(RuntimeError):
        bad.publish(1)
    assert counts == {'/bad': 0}
    assert signal.pthread_sigmask(signal.SIG_BLOCK, set()) == before
