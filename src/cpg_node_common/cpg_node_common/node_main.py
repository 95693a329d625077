"""The `main()` of the three nodes (cpg_network_node, flight_sim_node,
flight_controller_node): start rclpy, spin the node, stop cleanly.

* Ctrl-C (KeyboardInterrupt) and a context shut down from outside
  (ExternalShutdownException) end the spin quietly.
* A ValueError, in practice from the node's constructor (a parameter, a config file), is an
  invalid configuration: one line ``<name>: invalid configuration: <reason>`` and exit
  code 2 (the main job reports the node's last log line, docs/faults.md).
* Any other exception after the context was shut down (SIGTERM: rclpy may then fail inside
  spin() with an RCLError instead of ExternalShutdownException) is benign; before it, it
  is raised (a traceback, exit code 1).
* At exit, once the node was built: ``published_counts {json}`` (the main job compares it
  with the recording, docs/recording.md), then the node is destroyed and rclpy shut down.
"""
from __future__ import annotations

import json
from typing import Callable

import rclpy
from rclpy.executors import ExternalShutdownException

PUBLISHED_COUNTS = 'published_counts '


def run(node_factory: Callable, name: str, args=None, *,
        invalid_prefix: str = 'invalid configuration: ',
        shutdown_errors_benign: bool = True) -> None:
    """Run the node `node_factory()` until it is stopped (see the module docstring).

    name: the executable's name, the first word of the invalid-configuration line.
    invalid_prefix: what follows ``<name>: `` on that line, before the reason.
    shutdown_errors_benign: False raises any other exception even once the context is
    shut down (the controller's behaviour so far).
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        print(f'{name}: {invalid_prefix}{exc}', flush=True)
        raise SystemExit(2)
    except Exception:  # noqa: BLE001
        if not shutdown_errors_benign or node is None or rclpy.ok(context=node.context):
            raise
    finally:
        if node is not None:
            print(PUBLISHED_COUNTS + json.dumps(node.published_counts), flush=True)
            node.destroy_node()
        rclpy.try_shutdown()
