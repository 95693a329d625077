"""Count what each publisher of a node sends, for the main job's sent-vs-recorded table.

Used by cpg_network_node, flight_sim_node and flight_controller_node; each prints the
counts at exit (`published_counts {...}`), and the main job compares them with the
recording (docs/recording.md).
"""
import signal

STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


def count_publications(node) -> dict:
    """Wrap every publisher of `node` to count its messages, per topic.

    The node prints the counts at exit (`published_counts {...}`) so that a run can
    compare what was sent with what a recording holds.
    """
    counts = {}
    for pub in node.publishers:
        topic = pub.topic_name
        counts.setdefault(topic, 0)

        def counted(msg, _publish=pub.publish, _topic=topic):
            # SIGINT/SIGTERM held back while the message goes out and is counted: the
            # stop's KeyboardInterrupt landed between the two once (the recording held one
            # more than was "sent"), and counting on the interrupt over-counted once.
            held = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
            try:
                _publish(msg)
                counts[_topic] += 1
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, held)
        pub.publish = counted
    return counts
