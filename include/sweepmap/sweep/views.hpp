#pragma once
/// \file
/// Single camera views chosen by greedy set cover over the prior's targets. The pipeline uses
/// them as *gap views*: after the sweeps are placed, the targets that no sweep's photos would
/// see (on the prior) get a few extra views, each flown as a short slow pass so that the
/// time-triggered camera takes at least one photo there. The view-planning baseline (`nbv`)
/// uses the same candidates and cover for all targets.

#include <sweepmap/core/types.hpp>
#include <sweepmap/sim/camera_model.hpp>

#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <vector>

namespace sweepmap::map {
class TsdfMap;
class DistanceField;
}  // namespace sweepmap::map
namespace sweepmap::sweep {

/// Targets merged per cubic cell and per dominant axis of their normal (so the faces of a
/// corner stay apart): weighted mean position, mean normal, total weight.
struct TargetGroup {
  Vec3d position_m = Vec3d::Zero();
  Vec3d normal = Vec3d::UnitZ();
  double weight = 0.0;
};

/// Groups `positions` (weights 1 when `weights` is empty) in cells of `cell_m`. The order is
/// deterministic (by cell, then face); groups whose normals cancel out are dropped.
std::vector<TargetGroup> group_targets(std::span<const Vec3d> positions,
                                       std::span<const Vec3d> normals,
                                       std::span<const double> weights, double cell_m);

/// The groups merged again in coarser cells (weighted by their weights), those with
/// `only[i]` set when `only` is not empty: the seeds of candidate views.
std::vector<TargetGroup> regroup(std::span<const TargetGroup> groups, double cell_m,
                                 std::span<const std::uint8_t> only = {});

/// True when the line of sight from → to is clear (to is the target).
using SightTest = std::function<bool(const Vec3d& from, const Vec3d& to)>;
/// True when a drone may take a photo at this position.
using PlaceTest = std::function<bool(const Vec3d& position_m)>;

/// Lines of sight on the prior: its marching-cubes surface in an Embree scene. An empty prior
/// occludes nothing.
class PriorOccluder {
 public:
  explicit PriorOccluder(const map::TsdfMap& prior);
  ~PriorOccluder();
  PriorOccluder(const PriorOccluder&) = delete;
  PriorOccluder& operator=(const PriorOccluder&) = delete;
  /// Is from → to clear, ignoring the last `end_gap_m` before the target (its own surface)?
  bool clear(const Vec3d& from, const Vec3d& to, double end_gap_m) const;
  SightTest sight_test(double end_gap_m) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Lines of sight in a distance field (sphere tracing): blocked where the ray passes within
/// `min_distance_m` of a surface or where the field is unknown, up to `end_gap_m` before the
/// target. On the planning field (unknown space counts as a surface) this takes what the prior
/// never saw, such as a building's interior, as opaque; the prior's mesh alone does not, as
/// the walls a nadir recon sees badly are often not closed in it.
SightTest field_sight(const map::DistanceField& field, double min_distance_m, double end_gap_m);

/// field_sight on `planning` (unknown space a surface) up to `unknown_m` before the target, and
/// from there up to `end_gap_m` before it only a surface `surfaces` knows (unknown space not a
/// surface) blocks: the last metres may cross space the prior never saw, such as the unseen air
/// beside the target that makes it a target, but not a surface the prior saw. Both fields are
/// borrowed. `unknown_m` ≤ `end_gap_m`: field_sight itself.
SightTest field_sight_near_unknown(const map::DistanceField& planning,
                                   const map::DistanceField& surfaces, double min_distance_m,
                                   double end_gap_m, double unknown_m);

/// Is a level pass through `centre`, `half_length_m` each way in whichever horizontal direction
/// it runs, at least `clearance_m` from the field's surfaces (and in known space all along)? The
/// distance field changes by at most the distance moved, so samples on 16 level rays at quarter
/// steps, each clear by a quarter of the half length beyond `clearance_m`, cover every point of
/// every such pass (none lies farther than 0.232 half lengths from a sample). Unlike a ball of
/// clearance + half length around the centre, this asks no extra room above and below, where the
/// pass does not go: under a pipe or a canopy that is the room a view has.
bool level_pass_clear(const map::DistanceField& field, const Vec3d& centre, double half_length_m,
                      double clearance_m);

struct ViewParams {
  sim::CameraIntrinsics camera;
  double range_m = 22.4;      ///< resolution range R
  double theta_t_deg = 45.0;  ///< incidence limit
  double near_m = 0.3;        ///< targets closer than this to the camera do not count
  /// Stand-offs tried in order along a seed's normal; the first admissible one is kept.
  std::vector<double> standoffs_m{11.2};
  double min_z_m = -1e9, max_z_m = 1e9;  ///< camera height range
  double min_pitch_deg = -90.0, max_pitch_deg = 90.0;
  /// Elevations tried in order, each over all the stand-offs: the seed's normal raised by this
  /// many degrees towards the vertical (its azimuth kept). {0}: along the normal only, so a
  /// view of a low wall (normal level, the camera below `min_z_m` at every stand-off) is never
  /// made.
  std::vector<double> lifts_deg{0.0};
};

struct CandidateView {
  sim::CameraPose pose;
  std::vector<int> sees;  ///< indices of the target groups it sees well
};

/// One candidate per seed: at the first admissible stand-off along the seed's normal (raised by
/// the first of `lifts_deg` that gives one), looking back at it (pitch clamped to the range;
/// body yaw = camera yaw, gimbal yaw 0).
std::vector<CandidateView> candidate_views(std::span<const TargetGroup> seeds,
                                           const ViewParams& params, const PlaceTest& admissible);

/// Does the camera at `pose` see the group well: within R and beyond near_m, incidence below
/// θ_t, inside the image, clear line of sight?
bool sees_well(const sim::CameraPose& pose, const TargetGroup& g, const ViewParams& params,
               const SightTest& sight);

/// Fills `sees` of every view with the groups it sees well (among `eligible`, all when empty).
void compute_visibility(std::span<CandidateView> views, std::span<const TargetGroup> groups,
                        const ViewParams& params, const SightTest& sight,
                        std::span<const std::uint8_t> eligible = {});

/// Marks in `seen` (resized to groups.size()) every group some pose sees well.
void mark_seen(std::span<const sim::CameraPose> poses, std::span<const TargetGroup> groups,
               const ViewParams& params, const SightTest& sight, std::vector<std::uint8_t>& seen);

struct CoverParams {
  double goal_fraction = 0.97;   ///< stop when this share of the coverable weight is seen
  double min_gain = 0.001;       ///< ... or when the best view adds less than this share of all
  double min_gain_weight = 0.0;  ///< ... or less than this weight
  int max_views = 1500;
};

struct Cover {
  std::vector<int> chosen;  ///< indices into the views, in the order picked
  double total = 0.0;       ///< weight of the groups not covered beforehand
  double coverable = 0.0;   ///< ... of which some view sees
  double got = 0.0;         ///< ... of which the chosen views see
};

/// Lazy greedy weighted set cover. `covered` (groups already seen; resized to groups.size()
/// when shorter) is updated with what the chosen views see. Ties go to the lower index.
Cover greedy_cover(std::span<const CandidateView> views, std::span<const TargetGroup> groups,
                   std::vector<std::uint8_t>& covered, const CoverParams& params);

}  // namespace sweepmap::sweep
