#pragma once
/// \file
/// What the simulator flies: a flight as timed samples (any planner's output, resampled at a
/// fixed rate), the quadrotor follower (ideal tracking, or a first-order lag on position and
/// yaw like a real position controller), and the camera trigger that turns a flight into a
/// capture log of camera poses.

#include <sweepmap/sim/camera_model.hpp>

#include <vector>

namespace sweepmap::sim {

/// One state of a flight. Angles in degrees: `yaw_deg` the body heading, the camera's world yaw
/// is yaw_deg + gimbal_yaw_deg, its pitch gimbal_pitch_deg (positive up, −90 straight down).
struct FlightSample {
  double t_s = 0.0;
  Vec3d p = Vec3d::Zero();
  Vec3d v = Vec3d::Zero();
  Vec3d a = Vec3d::Zero();
  double yaw_deg = 0.0;
  double gimbal_pitch_deg = -90.0;
  double gimbal_yaw_deg = 0.0;
  bool capture = false;  ///< the camera may trigger here (e.g. on a lane or a sweep)
};

struct Flight {
  std::vector<FlightSample> samples;  ///< increasing t_s

  double duration_s() const { return samples.empty() ? 0.0 : samples.back().t_s; }
  double length_m() const {
    double l = 0.0;
    for (std::size_t i = 1; i < samples.size(); ++i) l += (samples[i].p - samples[i - 1].p).norm();
    return l;
  }
  /// The state at time t (linear interpolation between samples, clamped to the ends).
  FlightSample at(double t) const;
};

/// A photo: when and from where (camera pose: position, body yaw, gimbal yaw and pitch).
struct Capture {
  double t_s = 0.0;
  CameraPose pose;
};

/// Photos every `spacing_m` of distance travelled while `capture` holds (the first at the first
/// capturing sample). Distance is measured along the flown path.
std::vector<Capture> trigger_by_distance(const Flight& flight, double spacing_m);

/// Photos every `period_s` while `capture` holds.
std::vector<Capture> trigger_by_time(const Flight& flight, double period_s);

/// Follower with a first-order lag: the vehicle's position and yaw approach the reference with
/// time constant `tau_s` (0 = ideal tracking, the reference itself). Samples at the reference's
/// times; velocity re-derived from the lagged positions.
Flight follow(const Flight& reference, double tau_s);

/// A waypoint of a straight-leg flight: fly in a straight line to `p_m`, stopping there.
struct Waypoint {
  Vec3d p_m = Vec3d::Zero();
  bool capture = false;  ///< the leg ending here is a capture leg (the camera triggers on it)
  double gimbal_pitch_deg = -90.0;
};

struct LegLimits {
  double v_max_mps = 5.0;
  double a_max_mps2 = 2.0;
  double yaw_rate_dps = 90.0;  ///< turn-in-place rate at the corners
  double sample_hz = 20.0;
};

/// Stop-and-go flight through the waypoints (the first is the start): each leg a rest-to-rest
/// trapezoidal (or triangular) speed profile within the limits, heading along the leg, turning
/// in place at the corners. The time of such a leg has a closed form: see leg_time_s.
Flight fly_straight_legs(const std::vector<Waypoint>& waypoints, const LegLimits& limits);

/// Smooth flight through the waypoints: every corner is rounded by a circular arc of radius at
/// most `corner_radius_m` (smaller where a leg is too short for the arcs at both its ends), and
/// the speed follows the fastest profile with |v| ≤ v_max, |a| ≤ a_max — tangential and
/// centripetal together — and a yaw rate (v / radius on the arcs) ≤ yaw_rate, starting and
/// ending at rest. Straight-through waypoints (collinear legs) are flown without slowing down.
/// Reversals (turns above 170°) stop and turn in place. Heading along the path; photos allowed
/// on the parts of capture legs (an arc's first half belongs to the leg before its corner).
/// Sampled at `sample_hz`, plus one sample exactly where each photo stretch starts and ends.
Flight fly_smooth_path(const std::vector<Waypoint>& waypoints, const LegLimits& limits,
                       double corner_radius_m);

/// Duration of fly_smooth_path without sampling the flight (for planning the split).
double smooth_path_time_s(const std::vector<Waypoint>& waypoints, const LegLimits& limits,
                          double corner_radius_m);

/// Rest-to-rest time of a straight leg of `length_m` under the limits.
double leg_time_s(double length_m, double v_max_mps, double a_max_mps2);

}  // namespace sweepmap::sim
