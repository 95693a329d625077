# Windows of `make run`'s summary (summary.json "flight", the printed table), per scenario
# name: NAME: [t0_s, t1_s]. A scenario not listed here gets one window per phase of its
# timeline (from each labelled event to the next; the first, from 0 s, is "start"). Every
# summary also has final_2s, the last 2 s.
#
# The paper's flight (Section III): glide to 1.5 s, the switch and the climb to 10 s, the
# banked turn from 10 s (its first 5 s are the entry), the way back from 20 s.
paper_flight: &paper_flight
  glide: [0.0, 1.5]
  ascent: [0.0, 10.0]
  climb_before_turn: [5.0, 10.0]
  per_beat_before_turn: [7.5, 10.0]
  turn_entry: [10.0, 15.0]
  turn_steady: [15.0, 20.0]
  recovery: [20.0, 30.0]
paper_flight_eq19: *paper_flight
# Straight flight handed over from Eq. 19 to per-beat feedback at 2 s, the per-tick laws
# ramped out over 2-2.55 s; a longitudinal push from 8 s and a lateral push from 14 s.
beat_feedback_straight:
  eq19: [0.0, 2.0]
  handover: [2.0, 2.55]
  settling: [2.55, 3.0]
  held: [3.0, 8.0]
  longitudinal_push: [8.0, 14.0]
  lateral_push: [14.0, 17.0]
  recovery: [17.0, 20.0]
  after_handover: [2.55, 20.0]
  from_3s: [3.0, 20.0]
