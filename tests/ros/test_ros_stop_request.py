"""A stop request arrives in a signal handler, which Python runs on the main thread between two
bytecodes, possibly while that thread holds a lock. A simulator that outlived its launcher's
SIGKILL for 16 minutes was stuck there: its handler set the stop event, whose lock the
interrupted main thread held. The request must take no lock on the thread it interrupts; the
locked work happens on another thread once the lock is free."""

import os
import threading
import time


def test_a_stop_request_inside_the_stop_events_lock_returns_and_then_stops_the_stream():
    import rclpy
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from rollnoise_ros import rosenv

    saved = dict(os.environ)  # what prepare sets is this test's only
    rosenv.prepare("test")
    from rollnoise_ros.nodes.simulator import SimulatorNode

    ctx = Context()
    rclpy.init(context=ctx)
    node = None
    try:
        node = SimulatorNode(context=ctx, parameter_overrides=[Parameter("duration_s", value=30.0)])
        assert not node._stop.is_set() and node._thread.is_alive()
        lock = node._stop._cond  # the stop event's own lock, not re-entrant
        returned = threading.Event()

        def interrupted_inside_the_lock():  # what the handler did on the thread it interrupted
            with lock:
                node.request_stop()
                returned.set()

        caller = threading.Thread(target=interrupted_inside_the_lock, daemon=True)
        caller.start()
        caller.join(5.0)
        assert returned.is_set(), "request_stop blocked on a lock its own thread held"
        deadline = time.monotonic() + 10.0
        while node._thread.is_alive() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert node._stop.is_set() and not node._thread.is_alive()  # and the stream did stop
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)
        os.environ.clear()
        os.environ.update(saved)
