"""A node in an rclpy context of its own, with its executor: for tools that talk to the
stack from inside a process (the main job's clock watch, `cpg_param`).

No rclpy signal handler is installed, so Ctrl-C stays a KeyboardInterrupt for the tool
(rclpy's handler would only shut the context down and the tool would carry on).
"""
from __future__ import annotations

from typing import Optional


class PrivateNode:
    def __init__(self, name: str, domain_id: Optional[int] = None):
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
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_once(self, timeout_s: float) -> None:
        self.executor.spin_once(timeout_sec=timeout_s)

    def spin_until(self, future, timeout_s: float) -> bool:
        """Spin until `future` is done or `timeout_s` passed; True if done."""
        self.executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        return future.done()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)
