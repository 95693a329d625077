"""The Foxglove user script of config/foxglove_layout.json: body states from /odom.

It runs inside the Foxglove app (TypeScript), on the live view and on a recording alike,
and outputs ``/foxglove_script/body_state`` (roll, pitch, heading, heading rate, climb,
altitude, airspeed, angle of attack) for the layout's plots. The block between
``--- plain`` and ``--- end plain`` is plain JavaScript once its ``: number`` /
``: BodyState`` annotations are removed; the tests run it in node against the project's
own frame conversions.
"""

OUTPUT_TOPIC = '/foxglove_script/body_state'
FIELDS = ('roll_deg', 'pitch_deg', 'heading_deg', 'heading_rate_deg_s', 'climb_m_s',
          'altitude_m', 'airspeed_m_s', 'angle_of_attack_deg')

SOURCE = r'''// Body states of the flapping-wing vehicle from /odom, for the plots of
// config/foxglove_layout.json (a Foxglove user script: it runs in the app, on the live
// view and on a recording alike).
//
// /odom is REP-103: pose of base_link (FLU) in odom (ENU), twist in base_link (FLU).
// The angles are the paper's: aerospace ZYX Euler angles of the body (FRD) in NED
// (docs/frames.md); heading 0 = north, positive towards east; the heading rate is the
// Euler-angle rate (q sin(roll) + r cos(roll)) / cos(pitch) of the body rates p, q, r
// (FRD), positive turning right as in the flight summaries. Climb is the upward speed.
import { Input } from "./types";

type BodyState = {
  roll_deg: number;
  pitch_deg: number;
  heading_deg: number;
  heading_rate_deg_s: number;
  climb_m_s: number;
  altitude_m: number;
  airspeed_m_s: number;
  angle_of_attack_deg: number;
};

export const inputs = ["/odom"];
export const output = "/foxglove_script/body_state";

// --- plain: the computation (tested in node by the project's tests, types stripped)
const DEG = 180 / Math.PI;

function bodyState(pz: number, qx: number, qy: number, qz: number, qw: number, vx: number,
                   vy: number, vz: number, wy: number, wz: number): BodyState {
  // R: base_link (FLU) -> odom (ENU)
  const r00 = 1 - 2 * (qy * qy + qz * qz);
  const r10 = 2 * (qx * qy + qz * qw);
  const r20 = 2 * (qx * qz - qy * qw);
  const r21 = 2 * (qy * qz + qx * qw);
  const r22 = 1 - 2 * (qx * qx + qy * qy);
  // FRD -> NED is S R F (S swaps x/y and flips z, F flips y and z): ZYX Euler angles of it
  const pitch = Math.asin(Math.max(-1, Math.min(1, r20)));
  const roll = Math.atan2(r21, r22);
  const heading = Math.atan2(r00, r10);
  // body rates FRD from FLU
  const q = -wy;
  const r = -wz;
  const headingRate = (q * Math.sin(roll) + r * Math.cos(roll)) / Math.cos(pitch);
  const climb = r20 * vx + r21 * vy + r22 * vz;
  return {
    roll_deg: roll * DEG,
    pitch_deg: pitch * DEG,
    heading_deg: heading * DEG,
    heading_rate_deg_s: headingRate * DEG,
    climb_m_s: climb,
    altitude_m: pz,
    airspeed_m_s: Math.sqrt(vx * vx + vy * vy + vz * vz),
    angle_of_attack_deg: Math.atan2(-vz, vx) * DEG,
  };
}
// --- end plain

export default function script(event: Input<"/odom">): BodyState {
  const m = event.message;
  const p = m.pose.pose.position;
  const o = m.pose.pose.orientation;
  const v = m.twist.twist.linear;
  const w = m.twist.twist.angular;
  return bodyState(p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.y, w.z);
}
'''
