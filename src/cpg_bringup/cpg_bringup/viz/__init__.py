"""Visualization: the live view's scenes, the Foxglove layout, the vehicle picture."""
