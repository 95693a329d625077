"""Gain design for the paper's flight: the searches behind the per-tick laws
(docs/gain_search.md: glide_search, floquet_design, turn_search, flight_metrics) and the
per-beat LQR design on the wingbeat map (docs/beat_feedback.md: beat_lqr)."""
