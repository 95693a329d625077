"""Gain design for the paper's flight: the searches behind the per-tick laws
(docs/gain_search.md: glide_search, floquet_design, turn_search, flight_metrics), the
per-beat LQR design on the wingbeat map with corrections (docs/beat_feedback.md:
correction_map, beat_lqr, beat_scenario) and the flight envelope the setpoint tracker is
scheduled on (docs/commanded_flight.md: envelope)."""
