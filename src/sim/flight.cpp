#include <sweepmap/core/error.hpp>
#include <sweepmap/sim/flight.hpp>

#include <algorithm>
#include <cmath>

namespace sweepmap::sim {
namespace {

double wrap_deg(double a) {
  a = std::fmod(a + 180.0, 360.0);
  if (a < 0) a += 360.0;
  return a - 180.0;
}

FlightSample lerp(const FlightSample& a, const FlightSample& b, double t) {
  const double span = b.t_s - a.t_s;
  const double w = span > 0 ? std::clamp((t - a.t_s) / span, 0.0, 1.0) : 0.0;
  FlightSample s = a;
  s.t_s = t;
  s.p = a.p + w * (b.p - a.p);
  s.v = a.v + w * (b.v - a.v);
  s.a = a.a + w * (b.a - a.a);
  s.yaw_deg = a.yaw_deg + w * wrap_deg(b.yaw_deg - a.yaw_deg);
  s.gimbal_pitch_deg = a.gimbal_pitch_deg + w * (b.gimbal_pitch_deg - a.gimbal_pitch_deg);
  s.gimbal_yaw_deg = a.gimbal_yaw_deg + w * wrap_deg(b.gimbal_yaw_deg - a.gimbal_yaw_deg);
  s.capture = a.capture && b.capture;
  return s;
}

Capture capture_at(const FlightSample& s) {
  Capture c;
  c.t_s = s.t_s;
  c.pose.position_m = s.p;
  c.pose.body_yaw_deg = s.yaw_deg;
  c.pose.gimbal_yaw_deg = s.gimbal_yaw_deg;
  c.pose.gimbal_pitch_deg = s.gimbal_pitch_deg;
  return c;
}

}  // namespace

FlightSample Flight::at(double t) const {
  if (samples.empty()) return {};
  if (t <= samples.front().t_s) return samples.front();
  if (t >= samples.back().t_s) return samples.back();
  const auto it = std::upper_bound(samples.begin(), samples.end(), t,
                                   [](double x, const FlightSample& s) { return x < s.t_s; });
  return lerp(*(it - 1), *it, t);
}

std::vector<Capture> trigger_by_distance(const Flight& flight, double spacing_m) {
  if (!(spacing_m > 0.0)) throw InputError("camera trigger spacing must be positive");
  std::vector<Capture> out;
  double next = 0.0, travelled = 0.0;
  bool capturing = false;
  for (std::size_t i = 0; i < flight.samples.size(); ++i) {
    const FlightSample& s = flight.samples[i];
    if (!s.capture) {
      capturing = false;
      continue;
    }
    if (!capturing) {  // a new capture stretch: photo at its first sample
      capturing = true;
      travelled = 0.0;
      next = spacing_m;
      out.push_back(capture_at(s));
      continue;
    }
    const FlightSample& prev = flight.samples[i - 1];
    const double step = (s.p - prev.p).norm();
    // Place photos exactly at the spacing along the segment (interpolated in time).
    while (travelled + step >= next && step > 0.0) {
      const double w = (next - travelled) / step;
      out.push_back(capture_at(lerp(prev, s, prev.t_s + w * (s.t_s - prev.t_s))));
      next += spacing_m;
    }
    travelled += step;
  }
  return out;
}

std::vector<Capture> trigger_by_time(const Flight& flight, double period_s) {
  if (!(period_s > 0.0)) throw InputError("camera trigger period must be positive");
  std::vector<Capture> out;
  if (flight.samples.empty()) return out;
  for (double t = flight.samples.front().t_s; t <= flight.duration_s() + 1e-9; t += period_s) {
    const FlightSample s = flight.at(t);
    if (s.capture) out.push_back(capture_at(s));
  }
  return out;
}

Flight follow(const Flight& reference, double tau_s) {
  if (tau_s <= 0.0 || reference.samples.size() < 2) return reference;
  Flight out = reference;
  for (std::size_t i = 1; i < out.samples.size(); ++i) {
    const double dt = out.samples[i].t_s - out.samples[i - 1].t_s;
    const double k = 1.0 - std::exp(-dt / tau_s);
    FlightSample& s = out.samples[i];
    const FlightSample& prev = out.samples[i - 1];
    s.p = prev.p + k * (reference.samples[i].p - prev.p);
    s.yaw_deg = prev.yaw_deg + k * wrap_deg(reference.samples[i].yaw_deg - prev.yaw_deg);
    s.v = dt > 0 ? Vec3d((s.p - prev.p) / dt) : prev.v;
  }
  for (std::size_t i = 1; i < out.samples.size(); ++i) {
    const double dt = out.samples[i].t_s - out.samples[i - 1].t_s;
    out.samples[i].a =
        dt > 0 ? Vec3d((out.samples[i].v - out.samples[i - 1].v) / dt) : Vec3d::Zero();
  }
  return out;
}

double leg_time_s(double length_m, double v_max, double a_max) {
  if (length_m <= 0.0) return 0.0;
  const double d_ramp = v_max * v_max / a_max;  // accelerate + brake
  if (length_m >= d_ramp) return 2.0 * v_max / a_max + (length_m - d_ramp) / v_max;
  return 2.0 * std::sqrt(length_m / a_max);  // triangular profile
}

Flight fly_straight_legs(const std::vector<Waypoint>& wps, const LegLimits& lim) {
  if (!(lim.v_max_mps > 0 && lim.a_max_mps2 > 0 && lim.yaw_rate_dps > 0 && lim.sample_hz > 0)) {
    throw InputError("flight limits (speed, acceleration, yaw rate, sample rate) must be positive");
  }
  Flight f;
  if (wps.empty()) return f;
  const double dt = 1.0 / lim.sample_hz;
  double t = 0.0;
  double yaw = 0.0;
  // Initial heading: along the first leg.
  for (std::size_t i = 1; i < wps.size(); ++i) {
    const Vec3d d = wps[i].p_m - wps[0].p_m;
    if (d.head<2>().norm() > 1e-6) {
      yaw = rad2deg(std::atan2(d.y(), d.x()));
      break;
    }
  }
  auto push = [&](double time, const Vec3d& p, const Vec3d& v, const Vec3d& a, double yaw_deg,
                  double pitch, bool capture) {
    FlightSample s;
    s.t_s = time;
    s.p = p;
    s.v = v;
    s.a = a;
    s.yaw_deg = yaw_deg;
    s.gimbal_pitch_deg = pitch;
    s.capture = capture;
    f.samples.push_back(s);
  };
  push(0.0, wps[0].p_m, Vec3d::Zero(), Vec3d::Zero(), yaw, wps[0].gimbal_pitch_deg, false);
  for (std::size_t i = 1; i < wps.size(); ++i) {
    const Vec3d a = wps[i - 1].p_m, b = wps[i].p_m;
    const double len = (b - a).norm();
    if (len < 1e-9) continue;
    const Vec3d dir = (b - a) / len;
    const double pitch = wps[i].gimbal_pitch_deg;
    // Turn in place towards the leg's heading (horizontal legs only; vertical ones keep yaw).
    if (dir.head<2>().norm() > 1e-6) {
      const double target = rad2deg(std::atan2(dir.y(), dir.x()));
      const double turn = wrap_deg(target - yaw);
      const double turn_s = std::abs(turn) / lim.yaw_rate_dps;
      const int steps = static_cast<int>(std::ceil(turn_s / dt));
      for (int k = 1; k <= steps; ++k) {
        push(t + turn_s * k / steps, a, Vec3d::Zero(), Vec3d::Zero(), yaw + turn * k / steps, pitch,
             false);
      }
      t += turn_s;
      yaw = target;
    }
    // Rest-to-rest trapezoid along the leg.
    const double vm = std::min(lim.v_max_mps, std::sqrt(len * lim.a_max_mps2));
    const double t_acc = vm / lim.a_max_mps2, d_acc = 0.5 * vm * t_acc;
    const double t_cruise = (len - 2.0 * d_acc) / vm;
    const double total = 2.0 * t_acc + t_cruise;
    const int steps = std::max(1, static_cast<int>(std::ceil(total / dt)));
    for (int k = 1; k <= steps; ++k) {
      const double tau = total * k / steps;
      double s, v, acc;
      if (tau < t_acc) {
        s = 0.5 * lim.a_max_mps2 * tau * tau;
        v = lim.a_max_mps2 * tau;
        acc = lim.a_max_mps2;
      } else if (tau < t_acc + t_cruise) {
        s = d_acc + vm * (tau - t_acc);
        v = vm;
        acc = 0.0;
      } else {
        const double r = total - tau;
        s = len - 0.5 * lim.a_max_mps2 * r * r;
        v = lim.a_max_mps2 * r;
        acc = -lim.a_max_mps2;
      }
      push(t + tau, a + dir * s, dir * v, dir * acc, yaw, pitch, wps[i].capture);
    }
    t += total;
  }
  return f;
}

}  // namespace sweepmap::sim

namespace sweepmap::sim {
namespace {

/// A densely sampled path with curvature, leg flags and the speed profile along it.
struct Profile {
  std::vector<Vec3d> p, tangent;
  std::vector<double> s, kappa, v, t;
  std::vector<std::uint8_t> capture, stop;
  std::vector<double> pitch;
  double duration() const { return t.empty() ? 0.0 : t.back(); }
};

Profile build_profile(const std::vector<Waypoint>& w, const LegLimits& lim, double radius) {
  Profile pr;
  if (w.size() < 2) return pr;
  // Profile steps: fine on the arcs (chords close to the circle); on straights any step is
  // exact (constant acceleration per piece) but where speeding up meets slowing down.
  const double ds_arc = 0.2, ds_straight = 1.0;
  // Drop repeated waypoints.
  std::vector<Waypoint> pts;
  for (const auto& x : w) {
    if (pts.empty() || (x.p_m - pts.back().p_m).norm() > 1e-6) pts.push_back(x);
  }
  if (pts.size() < 2) return pr;
  const std::size_t n = pts.size();
  // Tangent length cut off each corner, and whether the corner is a full stop. A corner wants
  // radius · tan(θ/2); where the two corners of one leg want more than the leg's length, both
  // are scaled down so that they fit (a corner next to a straight-through waypoint may use its
  // whole leg).
  std::vector<double> want(n, 0.0), half_tan(n, 0.0), cut(n, 0.0), r_used(n, 0.0);
  std::vector<bool> reversal(n, false);
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const Vec3d a = pts[i].p_m - pts[i - 1].p_m, b = pts[i + 1].p_m - pts[i].p_m;
    const double theta = std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0));
    if (theta < 1e-3) continue;
    if (theta > deg2rad(170.0)) {
      reversal[i] = true;
      continue;
    }
    half_tan[i] = std::tan(0.5 * theta);
    want[i] = radius * half_tan[i];
  }
  std::vector<double> leg_scale(n, 1.0);  // leg i: from point i to i + 1
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double len = (pts[i + 1].p_m - pts[i].p_m).norm(), sum = want[i] + want[i + 1];
    if (sum > len) leg_scale[i] = len / sum;
  }
  for (std::size_t i = 1; i + 1 < n; ++i) {
    if (want[i] <= 0.0) continue;
    cut[i] = want[i] * std::min(leg_scale[i - 1], leg_scale[i]);
    r_used[i] = cut[i] / half_tan[i];
  }
  auto push = [&](const Vec3d& p, const Vec3d& tan, double kappa, bool capture, double pitch,
                  bool stop) {
    if (!pr.p.empty()) {
      const double step = (p - pr.p.back()).norm();
      if (step < 1e-9 && !stop) return;
      pr.s.push_back(pr.s.back() + step);
    } else {
      pr.s.push_back(0.0);
    }
    pr.p.push_back(p);
    pr.tangent.push_back(tan);
    pr.kappa.push_back(kappa);
    pr.capture.push_back(capture ? 1 : 0);
    pr.pitch.push_back(pitch);
    pr.stop.push_back(stop ? 1 : 0);
  };
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const Vec3d a = pts[i].p_m, b = pts[i + 1].p_m;
    const Vec3d d = (b - a).normalized();
    const double len = (b - a).norm();
    const bool cap = pts[i + 1].capture;
    const double pitch = pts[i + 1].gimbal_pitch_deg;
    // Straight part of leg i, between the corner cuts.
    const double s0 = cut[i], s1 = len - cut[i + 1];
    // At least two pieces, so that a short leg between two stops still gets a speed.
    const int steps = std::max(2, static_cast<int>(std::ceil((s1 - s0) / ds_straight)));
    for (int k = 0; k <= steps; ++k) {
      const bool stop =
          (k == 0 && (i == 0 || reversal[i])) || (k == steps && (i + 2 == n || reversal[i + 1]));
      push(a + d * (s0 + (s1 - s0) * k / steps), d, 0.0, cap, pitch, stop);
    }
    // The arc around corner i + 1.
    if (i + 2 < n && cut[i + 1] > 0.0) {
      const Vec3d c = pts[i + 1].p_m;
      const Vec3d d2 = (pts[i + 2].p_m - c).normalized();
      const Vec3d p0 = c - d * cut[i + 1], p1 = c + d2 * cut[i + 1];
      const double r = r_used[i + 1];
      // The centre lies a radius from p0, across d towards the new direction.
      const Vec3d centre = p0 + (d2 - d2.dot(d) * d).normalized() * r;
      const Vec3d u0 = (p0 - centre).normalized(), u1 = (p1 - centre).normalized();
      const double phi = std::acos(std::clamp(u0.dot(u1), -1.0, 1.0));
      const int arc_steps = std::max(2, static_cast<int>(std::ceil(r * phi / ds_arc)));
      const Vec3d axis = u0.cross(u1).normalized();
      for (int k = 1; k < arc_steps; ++k) {
        const double ang = phi * k / arc_steps;
        const Vec3d u = u0 * std::cos(ang) + axis.cross(u0) * std::sin(ang);
        const Vec3d tan = axis.cross(u).normalized();
        // The first half of the arc belongs to leg i, the second to leg i + 1.
        const bool half = k * 2 < arc_steps;
        push(centre + u * r, tan, 1.0 / r, half ? cap : pts[i + 2].capture,
             half ? pitch : pts[i + 2].gimbal_pitch_deg, false);
      }
    }
  }
  // Speed: caps from curvature (centripetal acceleration and yaw rate) and stops, then forward
  // and backward passes within the friction circle |a_t|² + (v² κ)² ≤ a_max². A piece between
  // two profile points has the larger curvature of its ends and a constant tangential
  // acceleration, so it honours the circle where it is fastest, hence everywhere on it.
  const std::size_t m = pr.p.size();
  const double vmax = lim.v_max_mps, amax = lim.a_max_mps2, yaw_rate = deg2rad(lim.yaw_rate_dps);
  auto piece_kappa = [&](std::size_t i) { return std::max(pr.kappa[i], pr.kappa[i + 1]); };
  auto speed_cap = [&](double kappa) {
    return kappa > 0.0 ? std::min({vmax, std::sqrt(amax / kappa), yaw_rate / kappa}) : vmax;
  };
  pr.v.assign(m, vmax);
  for (std::size_t i = 0; i < m; ++i) {
    if (pr.stop[i]) pr.v[i] = 0.0;
    if (i + 1 < m) {
      const double c = speed_cap(piece_kappa(i));
      pr.v[i] = std::min(pr.v[i], c);
      pr.v[i + 1] = std::min(pr.v[i + 1], c);
    }
  }
  // The fastest end speed² x reachable from v0 over `step` with curvature κ:
  // x = v0² + 2·step·sqrt(a² − (x κ)²), the larger root of a quadratic.
  auto reach = [&](double v0, double step, double kappa) {
    const double v0sq = v0 * v0, q = 4.0 * step * step;
    const double a2 = 1.0 + q * kappa * kappa;
    const double disc = v0sq * v0sq - a2 * (v0sq * v0sq - q * amax * amax);
    const double x = (v0sq + std::sqrt(std::max(0.0, disc))) / a2;
    return std::sqrt(std::max(x, v0sq));
  };
  for (std::size_t i = 1; i < m; ++i) {
    pr.v[i] = std::min(pr.v[i], reach(pr.v[i - 1], pr.s[i] - pr.s[i - 1], piece_kappa(i - 1)));
  }
  for (std::size_t i = m - 1; i-- > 0;) {
    pr.v[i] = std::min(pr.v[i], reach(pr.v[i + 1], pr.s[i + 1] - pr.s[i], piece_kappa(i)));
  }
  pr.t.assign(m, 0.0);
  for (std::size_t i = 1; i < m; ++i) {
    const double step = pr.s[i] - pr.s[i - 1];
    const double vavg = 0.5 * (pr.v[i] + pr.v[i - 1]);
    double dt = vavg > 1e-9 ? step / vavg : 0.0;
    if (pr.stop[i] && pr.stop[i - 1] && step < 1e-9) dt = 0.0;
    pr.t[i] = pr.t[i - 1] + dt;
  }
  return pr;
}

}  // namespace

double smooth_path_time_s(const std::vector<Waypoint>& waypoints, const LegLimits& limits,
                          double corner_radius_m) {
  const Profile pr = build_profile(waypoints, limits, corner_radius_m);
  // Turns in place where the flight stops and changes heading, as fly_smooth_path turns.
  double turns = 0.0;
  if (pr.p.empty()) return 0.0;
  auto heading = [](const Vec3d& t) { return rad2deg(std::atan2(t.y(), t.x())); };
  double yaw = heading(pr.tangent.front());
  for (std::size_t i = 0; i < pr.p.size(); ++i) {
    const double want = pr.tangent[i].head<2>().norm() > 1e-6 ? heading(pr.tangent[i]) : yaw;
    if (pr.stop[i]) turns += std::abs(wrap_deg(want - yaw)) / limits.yaw_rate_dps;
    yaw = want;
  }
  return pr.duration() + turns;
}

Flight fly_smooth_path(const std::vector<Waypoint>& waypoints, const LegLimits& lim,
                       double corner_radius_m) {
  if (!(lim.v_max_mps > 0 && lim.a_max_mps2 > 0 && lim.yaw_rate_dps > 0 && lim.sample_hz > 0)) {
    throw InputError("flight limits (speed, acceleration, yaw rate, sample rate) must be positive");
  }
  const Profile pr = build_profile(waypoints, lim, corner_radius_m);
  Flight f;
  if (pr.p.empty()) {
    if (!waypoints.empty()) {
      FlightSample s;
      s.p = waypoints.front().p_m;
      f.samples.push_back(s);
    }
    return f;
  }
  const double dt = 1.0 / lim.sample_hz;
  auto heading = [](const Vec3d& t) { return rad2deg(std::atan2(t.y(), t.x())); };
  double extra = 0.0;  // time spent turning in place so far
  double yaw = heading(pr.tangent.front());
  std::size_t k = 0;
  for (std::size_t i = 0; i < pr.p.size(); ++i) {
    // A stop with a change of heading: turn in place first.
    const double want = pr.tangent[i].head<2>().norm() > 1e-6 ? heading(pr.tangent[i]) : yaw;
    const double turn = wrap_deg(want - yaw);
    if (pr.stop[i] && std::abs(turn) > 1e-6) {
      const double turn_s = std::abs(turn) / lim.yaw_rate_dps;
      const int steps = static_cast<int>(std::ceil(turn_s / dt));
      for (int j = 1; j <= steps; ++j) {
        FlightSample s;
        s.t_s = pr.t[i] + extra + turn_s * j / steps;
        s.p = pr.p[i];
        s.yaw_deg = yaw + turn * j / steps;
        s.gimbal_pitch_deg = pr.pitch[i];
        f.samples.push_back(s);
      }
      extra += turn_s;
      yaw = want;
    }
    if (i + 1 >= pr.p.size()) break;
    const double t0 = pr.t[i] + extra, t1 = pr.t[i + 1] + extra;
    // The state at time t on piece i (constant acceleration along it: s(τ) from v_i, v_{i+1}).
    // A piece belongs to the leg of its far end, so its photo flag is that point's.
    auto state = [&](double t) {
      const double span = t1 - t0, step = pr.s[i + 1] - pr.s[i];
      const double tau = t - t0, v0 = pr.v[i], v1 = pr.v[i + 1];
      const double acc = span > 0 ? (v1 - v0) / span : 0.0;
      const double sl = std::clamp(v0 * tau + 0.5 * acc * tau * tau, 0.0, step);
      const double w = step > 0 ? sl / step : 0.0;
      FlightSample s;
      s.t_s = t;
      s.p = pr.p[i] + w * (pr.p[i + 1] - pr.p[i]);
      const Vec3d tan = (pr.tangent[i] * (1.0 - w) + pr.tangent[i + 1] * w).normalized();
      const double v = v0 + acc * tau;
      const double kappa = std::max(pr.kappa[i], pr.kappa[i + 1]);
      s.v = tan * v;
      // Tangential plus centripetal (towards the turn's inside: the change of tangent).
      Vec3d normal = pr.tangent[i + 1] - pr.tangent[i];
      normal -= normal.dot(tan) * tan;
      normal = normal.norm() > 1e-12 ? Vec3d(normal.normalized()) : Vec3d::Zero();
      s.a = tan * acc + normal * (v * v * kappa);
      if (tan.head<2>().norm() > 1e-6) yaw = heading(tan);
      s.yaw_deg = yaw;
      s.gimbal_pitch_deg = pr.pitch[i + 1];
      s.capture = pr.capture[i + 1];
      return s;
    };
    if (f.samples.empty()) {
      FlightSample s = state(t0);
      s.capture = false;
      f.samples.push_back(s);
    }
    // Where photos start or stop, a sample exactly there (photos allowed), so that the camera
    // triggers from the very start of a capture stretch to its very end.
    if (i > 0 && pr.capture[i + 1] != pr.capture[i] && pr.s[i + 1] > pr.s[i]) {
      FlightSample s = state(t0);
      s.capture = true;
      if (f.samples.back().t_s < t0 - 1e-9) {
        f.samples.push_back(s);
      } else if ((f.samples.back().p - s.p).norm() < 1e-9) {
        f.samples.back().capture = true;
      }
    }
    // Samples at the fixed rate inside (t_i, t_{i+1}].
    while (static_cast<double>(k + 1) * dt <= t1 + 1e-12) {
      const double t = static_cast<double>(++k) * dt;
      if (t <= t0 + 1e-9) continue;
      f.samples.push_back(state(t));
    }
  }
  // End exactly at the last point, at rest.
  FlightSample last;
  last.t_s = pr.t.back() + extra;
  last.p = pr.p.back();
  last.yaw_deg = yaw;
  last.gimbal_pitch_deg = pr.pitch.back();
  if (f.samples.back().t_s < last.t_s - 1e-9) f.samples.push_back(last);
  return f;
}

}  // namespace sweepmap::sim
