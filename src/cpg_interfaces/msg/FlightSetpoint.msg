# A flight setpoint for flight_controller_node (topic flight_setpoint). SI units.
# A value outside the flight envelope (config/envelope.npz) is clamped to it, and the
# clamp is reported on /diagnostics (WARN).
std_msgs/Header header

# 'flapping' or 'gliding' (the airspeed, climb and turn setpoints apply in flapping flight).
string mode

float64 airspeed_m_s
# Up positive.
float64 climb_rate_m_s
# Heading rate in the world ENU frame (REP-103): positive is counter-clockwise seen from
# above, a left turn.
float64 turn_rate_rad_s
