"""Periodic orbits of the closed loop and their stability: the wingbeat map (`loop_map`),
its fixed points and Floquet multipliers (`floquet`), trimmed flight (`trim`) and the
paper's Appendix A model (`appendix_a`), every orbit and trim solved by the one damped
Newton of `newton`. Built on the in-process loop; used by the gain design (`gains`) and
the studies (`studies`)."""
