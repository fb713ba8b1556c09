"""DiagnosticsReporter: per-cause counters, warn once, levels, publication on /diagnostics."""

import time

import pytest

rclpy = pytest.importorskip('rclpy')

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402

from topomap_ros.nodes import conversions as conv  # noqa: E402
from topomap_ros.nodes._diagnostics import DiagnosticsReporter  # noqa: E402

pytestmark = pytest.mark.ros


@pytest.fixture
def ctx():
    c = Context()
    rclpy.init(context=c)
    yield c
    rclpy.try_shutdown(context=c)


def test_counters_levels_and_warn_once(ctx):
    node = rclpy.create_node('diag_subject', namespace='/ns', context=ctx)
    warnings = []
    logger = node.get_logger()
    original = logger.warning
    logger.warning = lambda msg, **kw: (warnings.append(msg), original(msg, **kw))
    try:
        d = DiagnosticsReporter(node, 'unit test', period=0.0)
        st = d.status()
        assert st.level == DiagnosticStatus.OK and st.message == 'OK'
        assert st.name == 'diag_subject: unit test' and st.hardware_id == '/ns/diag_subject'
        assert d.problem('empty_scan', 'dropped an empty scan') == 1
        assert d.problem('empty_scan', 'dropped an empty scan') == 2
        d.problem('missing_image', 'no image')
        assert len(warnings) == 2  # once per cause
        d.count('fingerprints_published', 3)
        d.set_value('kind', 'sonar_radius')
        st = d.status()
        assert st.level == DiagnosticStatus.WARN and 'missing_image' in st.message
        kv = {v.key: v.value for v in st.values}
        assert kv['problem/empty_scan'] == '2' and kv['problem/missing_image'] == '1'
        assert kv['fingerprints_published'] == '3' and kv['kind'] == 'sonar_radius'
        assert kv['problems_total'] == '3'
        d.publish()
        st = d.status()  # nothing new since the last publication
        assert st.level == DiagnosticStatus.OK and '3 bad input(s) in total' in st.message
        assert d.problems() == {'empty_scan': 2, 'missing_image': 1}
        # copies: what a caller does to them is not counted
        d.problems()['empty_scan'] = 99
        d.counts()['fingerprints_published'] = 99
        assert d.problems('empty_scan') == 2 and d.counts('fingerprints_published') == 3
        assert d.total_problems == 3
        # several found at once: each counted, one warning
        assert d.problem('undecodable_message', '4 records', increment=4) == 4
        assert d.problem('undecodable_message', '1 record') == 5 and len(warnings) == 3
        assert d.total_problems == 8
        # problems, counters, values, total: each group sorted by key, whatever the order
        # they were first counted in
        d2 = DiagnosticsReporter(node, 'order', period=0.0)
        d2.problem('zz_cause', 'z')
        d2.problem('aa_cause', 'a')
        d2.count('yy_count')
        d2.count('bb_count')
        d2.set_value('xx', 1)
        d2.set_value('cc', 2)
        assert [v.key for v in d2.status().values] == [
            'problem/aa_cause', 'problem/zz_cause', 'bb_count', 'yy_count', 'cc', 'xx',
            'problems_total']
    finally:
        node.destroy_node()


def test_published_periodically_on_absolute_topic(ctx):
    node = rclpy.create_node('diag_pub', namespace='/robot1', context=ctx)
    listener = rclpy.create_node('diag_listener', context=ctx)
    got = []
    listener.create_subscription(DiagnosticArray, '/diagnostics', got.append,
                                 conv.diagnostics_qos())
    d = DiagnosticsReporter(node, 'periodic', period=0.1)
    d.problem('bad_scan', 'x')
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(listener)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and not any(
            s.name == 'diag_pub: periodic' for a in got for s in a.status):
        ex.spin_once(timeout_sec=0.02)
    ex.shutdown()
    arrays = [a for a in got if any(s.name == 'diag_pub: periodic' for s in a.status)]
    assert arrays
    (status,) = arrays[0].status
    assert status.hardware_id == '/robot1/diag_pub'
    assert {v.key: v.value for v in status.values}['problem/bad_scan'] == '1'
    stamp = arrays[0].header.stamp.sec + arrays[0].header.stamp.nanosec * 1e-9
    assert abs(stamp - time.time()) < 60             # stamped now, not left at 0
    node.destroy_node()
    listener.destroy_node()


def test_published_level_is_warn_for_new_problems_then_ok(ctx):
    node = rclpy.create_node('diag_levels', context=ctx)
    listener = rclpy.create_node('diag_level_listener', context=ctx)
    got = []
    listener.create_subscription(DiagnosticArray, '/diagnostics', got.append,
                                 conv.diagnostics_qos())
    d = DiagnosticsReporter(node, 'levels', period=0.0)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(listener)

    def published(count):
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and len(statuses()) < count:
            ex.spin_once(timeout_sec=0.02)
        return statuses()

    def statuses():
        return [s for a in got for s in a.status if s.name == 'diag_levels: levels']
    try:
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and d._pub.get_subscription_count() == 0:
            ex.spin_once(timeout_sec=0.02)
        d.problem('bad_scan', 'x')
        d.publish()                     # the report that carries the new problem warns
        d.publish()                     # nothing new since: OK
        first, second = published(2)[:2]
        assert first.level == DiagnosticStatus.WARN and 'bad_scan' in first.message
        assert second.level == DiagnosticStatus.OK
        assert {v.key: v.value for v in second.values}['problem/bad_scan'] == '1'
    finally:
        ex.shutdown()
        node.destroy_node()
        listener.destroy_node()


def test_the_nodes_report_their_counters_from_the_first_report(tmp_path):
    """Before the first message a counter reads 0 rather than being missing, so a
    monitor sees at once that, say, no scan has come; a replay's too."""
    from topomap_ros.bag import synth_bag  # noqa: PLC0415
    from rclpy.parameter import Parameter  # noqa: PLC0415
    from topomap_ros.nodes.mapper import Mapper  # noqa: PLC0415
    from topomap_ros.nodes.place_detector import PlaceDetector  # noqa: PLC0415
    from topomap_ros.nodes.traversal import Traversal  # noqa: PLC0415
    from _ros_spin import private_context  # noqa: PLC0415

    def values(diag):
        return {v.key: v.value for v in diag.status().values}

    with private_context() as ctx:
        cases = [
            (Mapper, {}, '_diag', ('received', 'processed', 'dropped')),
            (PlaceDetector, {'kind': 'both'}, 'diag',
             ('scans_received', 'images_received', 'scans_too_close', 'visits_detected',
              'fingerprints_published')),
            (Traversal, {}, 'diag', ('visits', 'scans_published', 'panoramas_published')),
            (Traversal, {'mode': 'fingerprints'}, 'diag',
             ('visits', 'fingerprints_published')),
            (Traversal, {'mode': 'bag', 'bag_path': str(tmp_path / 'walk')}, 'diag',
             ('visits', 'replayed/place_fingerprint', 'replayed/traversal/true_place'))]
        synth_bag(tmp_path / 'walk', length=3, seed=0)
        for cls, params, attr, keys in cases:
            node = cls(context=ctx, parameter_overrides=[Parameter(k, value=v)
                                                         for k, v in params.items()])
            try:
                if cls is Mapper:
                    node._publish_diagnostics()       # its values are set per report
                got = values(getattr(node, attr))
                assert all(got.get(k) == '0' for k in keys), (cls.__name__, got)
            finally:
                if cls is Mapper:
                    node.shutdown()
                node.destroy_node()


def test_the_message_counts_the_problems_by_kind(ctx):
    # before: every problem was a "bad input", a failed re-induction and a bug too
    node = rclpy.create_node('diag_kinds', context=ctx)
    try:
        d = DiagnosticsReporter(node, 'kinds', period=0.0, kinds={
            'reinduce_failed': 'failed re-induction(s)', 'filter_error': 'internal error(s)'})
        d.problem('reinduce_failed', 'process died', increment=2)
        st = d.status()
        assert st.level == DiagnosticStatus.WARN
        assert st.message == ('2 failed re-induction(s) since the last report; last '
                              'reinduce_failed: process died')
        d.publish()
        d.problem('filter_error', 'a bug')
        d.problem('empty_scan', 'empty')
        # what is new since the last report, bad inputs first
        assert d.status().message == ('1 bad input(s), 1 internal error(s) since the last '
                                      'report; last empty_scan: empty')
        d.publish()
        st = d.status()
        assert st.level == DiagnosticStatus.OK
        assert st.message == ('OK (1 bad input(s), 2 failed re-induction(s), 1 internal '
                              'error(s) in total)')
        # the keys are the causes', as before
        kv = {v.key: v.value for v in st.values}
        assert (kv['problem/reinduce_failed'], kv['problem/filter_error'],
                kv['problem/empty_scan'], kv['problems_total']) == ('2', '1', '1', '4')
    finally:
        node.destroy_node()


def test_publishing_after_the_context_shut_down_is_silent(ctx):
    # a timer may fire during shutdown: diagnostics must never take a node down
    node = rclpy.create_node('diag_late', context=ctx)
    d = DiagnosticsReporter(node, 'late', period=0.0)
    d.problem('bad_scan', 'x')
    rclpy.shutdown(context=ctx)
    d.publish()
    assert d.problems() == {'bad_scan': 1}
