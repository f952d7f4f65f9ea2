#pragma once
/// \file
/// Sweeps from clusters (DESIGN §2 Sweeps, thesis §4.3, eqs 4.9–4.12): a straight pass along the
/// cluster's principal axis l at stand-off d_o along its normal n, the camera aimed along −n.
/// Beyond the thesis: the stand-off is capped by the resolution range R (a cluster too tall for
/// one pass becomes stacked parallel passes), the segment is checked against the ESDF with the
/// safety radius and the camera's line of sight is checked too (blocked: the observation
/// direction is rotated in small steps, up then sideways), and every sweep reports the fraction
/// of its cluster's targets that fall inside the camera frustum, unoccluded, from its line.

#include <sweepmap/cluster/dbscan.hpp>
#include <sweepmap/core/types.hpp>
#include <sweepmap/map/distance_field.hpp>
#include <sweepmap/sim/camera_model.hpp>
#include <sweepmap/traj/types.hpp>

#include <span>
#include <string>
#include <vector>

namespace sweepmap::sweep {

struct SweepParams {
  sim::CameraIntrinsics camera;
  double gsd_m = 0.05;          ///< resolution range R = gsd · f (22.4 m by default)
  double range_margin_m = 2.0;  ///< stand-offs stay below R − this
  /// Safety inflation added to d_o (thesis: 20·v_s), in voxels.
  double inflation_voxels = 20.0;
  double safety_radius_m = 1.0;    ///< every sweep point keeps this distance to any surface
  double min_standoff_m = 2.0;     ///< never closer than this to the surface
  double pass_overlap = 0.2;       ///< vertical overlap between stacked passes (fraction of one)
  double rotation_step_deg = 5.0;  ///< blocked: rotate the observation direction by this step
  double max_rotation_deg = 40.0;  ///< ... up to this (beyond θ_t the views would not count)
  double theta_t_deg = 45.0;       ///< incidence limit for the in-view check
  double min_half_length_m = 1.0;  ///< shorter sweeps are stretched to this half length
  /// A pass whose line is blocked in places (whatever the direction) is flown as its free
  /// pieces, each at least `min_piece_m` long, instead of being given up.
  bool split_blocked_passes = true;
  double min_piece_m = 3.0;
  /// A sweep that sees less than this fraction of its targets from its line is not flown.
  double min_in_view = 0.0;
  /// Two passes of a cluster whose lines run within max(this, ¼ stand-off) of each other,
  /// looking the same way (within 15°), are flown once.
  double duplicate_distance_m = 2.0;
  double sample_step_m = 0.0;  ///< ESDF checks every this along lines; ≤ 0: voxel size
  double speed_mps = 0.0;      ///< written into traj::Sweep (≤ 0: the trajectory stage picks)
  /// Use the plane fitted to the cluster's positions as its normal when that plane is flat
  /// (smallest spread < 0.25 × the middle one) and within `plane_fit_max_deg` of the mean
  /// normal; else the mean normal n_c.
  bool fit_plane_normal = true;
  double plane_fit_max_deg = 30.0;

  double range_m() const { return gsd_m * camera.fx(); }
};

/// One sweep (one pass of a cluster).
struct Sweep {
  int id = 0;
  int cluster = 0;
  int pass = 0, passes = 1;                               ///< stacked passes of the cluster
  Vec3d entry_m = Vec3d::Zero(), exit_m = Vec3d::Zero();  ///< the entrances (flight positions)
  Vec3d normal = Vec3d::UnitX();     ///< the surface's normal n (cluster; plane fit)
  Vec3d view_dir = -Vec3d::UnitX();  ///< where the camera looks (−n, rotated if blocked)
  Vec3d axis = Vec3d::UnitY();       ///< l, entry → exit
  Vec3d centroid_m = Vec3d::Zero();  ///< c̄ (of the pass's share)
  double half_length_m = 0.0;        ///< d* (4.9)
  double half_height_m = 0.0;        ///< h* (4.11) of the whole cluster
  double standoff_m = 0.0;           ///< d_o (4.12) + inflation, capped by R − margin
  double rotation_deg = 0.0;         ///< how far the view was rotated off −n
  double gimbal_pitch_deg = 0.0;     ///< camera pitch (positive up)
  double gimbal_yaw_deg = 0.0;       ///< camera yaw relative to the body (body along l)
  double camera_yaw_deg = 0.0;       ///< camera world yaw
  double targets_in_view = 0.0;      ///< fraction of the pass's targets seen from the line
  std::size_t targets = 0;           ///< targets assigned to this pass
  double min_clearance_m = 0.0;      ///< smallest ESDF distance along the segment
  /// Flown at this speed (gap views: slow, so the camera takes its photos there); ≤ 0: the
  /// trigger's speed for the stand-off.
  double speed_mps = 0.0;

  bool gap_view() const { return cluster < 0; }

  double length_m() const { return (exit_m - entry_m).norm(); }
  /// The trajectory stage's sweep (camera along −normal: the observation direction's normal).
  traj::Sweep to_traj(double speed_mps = 0.0) const {
    traj::Sweep s;
    s.entry_m = entry_m;
    s.exit_m = exit_m;
    s.normal = -view_dir;
    s.speed_mps = speed_mps;
    s.standoff_m = standoff_m;
    return s;
  }
};

/// A cluster that got no sweep, and why.
struct Unplaced {
  int cluster = 0;
  int pass = 0;
  std::string reason;
};

struct SweepSet {
  std::vector<Sweep> sweeps;
  std::vector<Unplaced> unplaced;
  double seconds = 0.0;
  /// Targets of placed sweeps seen from their line / all clustered targets.
  double targets_in_view = 0.0;
};

/// Sweeps for every cluster of `c` over the points it clustered. `field` is the prior's ESDF
/// (unknown space counts as occupied for the drone, as free for lines of sight).
SweepSet make_sweeps(const cluster::Clustering& c, std::span<const Vec3d> positions,
                     std::span<const Vec3f> normals, double voxel_size_m,
                     const map::DistanceField& field, const SweepParams& params = {});

/// Stand-off of eq 4.12 for a half height h* with a field of view `fov_deg` across the sweep.
inline double standoff_for(double half_height_m, double fov_deg) {
  return half_height_m / std::tan(0.5 * deg2rad(fov_deg));
}

}  // namespace sweepmap::sweep
