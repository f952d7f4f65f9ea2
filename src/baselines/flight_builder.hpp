#pragma once
// Pieces shared by the baselines: stop-and-go flights assembled from legs, hovers and circles
// with the camera aimed per piece, and transits on the prior map (straight when free, else a
// dog-leg over the obstacles at the lowest free altitude up to the transit altitude).
#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/sim/flight.hpp>

#include <limits>
#include <map>
#include <optional>
#include <utility>
#include <vector>

namespace sweepmap::baselines::detail {

/// Is the segment a → b at least `clearance` from every surface of the prior (unknown space
/// counts as blocked)? Checked every `step` metres. Points at or above `free_above_z` count as
/// free: the operator states the area's highest point, so nothing stands a clearance above it.
bool segment_free(const map::DistanceField& field, const Vec3d& a, const Vec3d& b, double clearance,
                  double step, double free_above_z = std::numeric_limits<double>::infinity());

/// Where the camera looks during a piece of flight.
struct Aim {
  bool look_at = false;          ///< aim at `target` (else the fixed world yaw and pitch)
  double yaw_deg = 0.0;          ///< world yaw of the camera
  double pitch_deg = -90.0;      ///< pitch, positive up
  Vec3d target = Vec3d::Zero();  ///< look_at: the point aimed at
  double min_pitch_deg = -90.0, max_pitch_deg = 30.0;

  static Aim fixed(double yaw, double pitch) {
    Aim a;
    a.yaw_deg = yaw;
    a.pitch_deg = pitch;
    return a;
  }
  static Aim at(const Vec3d& p) {
    Aim a;
    a.look_at = true;
    a.target = p;
    return a;
  }
  /// Sets the sample's gimbal so that the camera looks as asked (body yaw unchanged).
  void apply(sim::FlightSample& s) const;
};

/// A stop-and-go flight assembled piece by piece; every piece starts and ends at rest.
class FlightBuilder {
 public:
  FlightBuilder(const Vec3d& start, const sim::LegLimits& limits);

  const Vec3d& position() const { return position_; }
  double time_s() const { return flight_.duration_s(); }
  const sim::Flight& flight() const { return flight_; }

  /// Straight legs through `points` (from the current position), stopping at every corner.
  void legs(const std::vector<Vec3d>& points, const Aim& aim);
  /// Rounded legs through `points` (corner radius at most `radius_m`), flown without stopping.
  void smooth(const std::vector<Vec3d>& points, const Aim& aim, double radius_m);
  /// Hover where the drone is for `seconds`.
  void hover(double seconds, const Aim& aim);

 private:
  void append(const sim::Flight& piece, const Aim& aim);
  sim::LegLimits limits_;
  Vec3d position_;
  sim::Flight flight_;
};

/// Transits on the prior: straight when the segment keeps the clearance, else up, across and
/// down at the lowest altitude (2 m steps, up to `transit_z_m`) where all three legs do.
class Transits {
 public:
  Transits(const map::DistanceField& field, double clearance_m, double step_m, double transit_z_m,
           double v_max_mps, double a_max_mps2,
           double free_above_z = std::numeric_limits<double>::infinity());
  /// The points to fly through after `a`, ending at `b`; nullopt when no such path is free.
  std::optional<std::vector<Vec3d>> path(const Vec3d& a, const Vec3d& b) const;
  /// Stop-and-go time of path(a, b); `unreachable_s` when there is none.
  double time_s(const Vec3d& a, const Vec3d& b) const;
  static constexpr double unreachable_s = 1e6;

 private:
  const map::DistanceField& field_;
  double clearance_, step_, transit_z_, v_, a_, free_z_;
};

/// Stop-and-go time through `points` (from `start`) under the limits, without yaw turns.
double legs_time_s(const Vec3d& start, const std::vector<Vec3d>& points, double v_max,
                   double a_max);

/// Flight samples of `flight` closer than `clearance_m` to the prior's surfaces (or in unknown
/// space).
int prior_violations(const map::DistanceField& field, const sim::Flight& flight,
                     double clearance_m);

}  // namespace sweepmap::baselines::detail
