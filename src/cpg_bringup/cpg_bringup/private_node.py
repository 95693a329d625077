"""A node in an rclpy context of its own, with its executor: for tools that talk to the
stack from inside a process (the main job's clock watch, `cpg_param`, the HIL bench's and
the fault tests' probes).

No rclpy signal handler is installed, so Ctrl-C stays a KeyboardInterrupt for the tool
(rclpy's handler would only shut the context down and the tool would carry on).
`spin_in_background()` spins the executor in a daemon thread instead of the caller's.
"""
from __future__ import annotations

import threading
from typing import Optional


class PrivateNode:
    def __init__(self, name: str, domain_id: Optional[int] = None, events: bool = False):
        """events: rclpy's EventsExecutor (about half the cost per message; spun with a
        timeout only, see ../shared/ENVIRONMENT.md) instead of the SingleThreadedExecutor."""
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context,
                                      start_parameter_services=False, enable_rosout=False)
        if events:
            from rclpy.experimental import EventsExecutor
            self.executor = EventsExecutor(context=self.context)
        else:
            self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = None
        self._running = False
        self._calls = []
        self._calls_lock = threading.Lock()

    def spin_in_background(self, timeout_s: float = 0.02) -> None:
        """Spin the executor in a daemon thread until close()."""
        self._running = True

        def spin():
            while self._running:
                with self._calls_lock:
                    calls, self._calls = self._calls, []
                for fn, done in calls:
                    try:
                        fn()
                    finally:
                        done.set()
                try:
                    self.executor.spin_once(timeout_sec=timeout_s)
                except Exception:  # noqa: BLE001 - the context going down under close()
                    if self._running:
                        raise
                    return
        self._thread = threading.Thread(target=spin, daemon=True)
        self._thread.start()

    def in_spin_thread(self, fn, timeout_s: float = 5.0) -> None:
        """Run fn() in the spinning thread between two spins and wait for it: destroying
        an entity while another thread waits on it in the executor breaks the executor."""
        if self._thread is None:
            fn()
            return
        done = threading.Event()
        with self._calls_lock:
            self._calls.append((fn, done))
        if not done.wait(timeout_s):
            raise TimeoutError(f'the spinning thread did not run {fn} within {timeout_s} s')

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, future, timeout_s: float) -> bool:
        """Spin until `future` is done or `timeout_s` passed; True if done."""
        self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        return future.done()

    def close(self) -> None:
        if self._thread is not None:
            self._running = False
            self._thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
