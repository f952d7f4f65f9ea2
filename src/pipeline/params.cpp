#include <sweepmap/core/error.hpp>
#include <sweepmap/pipeline/params.hpp>

#include <nlohmann/json.hpp>

#include <fstream>
#include <functional>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <variant>
#include <vector>

namespace sweepmap {
namespace {

using Json = nlohmann::json;

/// One parameter: its key, where it lives in the struct and its admissible range.
struct Field {
  const char* key;
  std::variant<int PipelineParams::*, double PipelineParams::*, std::uint64_t PipelineParams::*,
               std::int64_t PipelineParams::*, bool PipelineParams::*,
               std::string PipelineParams::*>
      member;
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  std::vector<std::string> choices = {};
};

const std::vector<Field>& fields() {
  using P = PipelineParams;
  static const std::vector<Field> f = {
      {"drones", &P::drones, 1, 64},
      {"seed", &P::seed, 0, 1.8e19},
      {"voxel_m", &P::voxel_m, 0, 5},
      {"gsd_m", &P::gsd_m, 1e-3, 1},
      {"theta_t_deg", &P::theta_t_deg, 1, 89},
      {"safety_radius_m", &P::safety_radius_m, 0, 50},
      {"v_max_mps", &P::v_max_mps, 0.1, 30},
      {"a_max_mps2", &P::a_max_mps2, 0.05, 20},
      {"camera.width_px", &P::width_px, 16, 8192},
      {"camera.height_px", &P::height_px, 16, 8192},
      {"camera.hfov_deg", &P::hfov_deg, 5, 170},
      {"camera.vfov_deg", &P::vfov_deg, 5, 170},
      {"camera.trigger_hz", &P::trigger_hz, 0.05, 30},
      {"camera.front_overlap", &P::front_overlap, 0, 0.95},
      {"recon.altitude_m", &P::recon_altitude_m, -1e4, 1e4},
      {"recon.side_overlap", &P::recon_side_overlap, 0, 0.95},
      {"recon.front_overlap", &P::recon_front_overlap, 0, 0.95},
      {"recon.speed_mps", &P::recon_speed_mps, 0.1, 30},
      {"recon.accel_mps2", &P::recon_accel_mps2, 0.05, 20},
      {"recon.prior_depth", &P::prior_depth, 0, 0, {"completed", "gt"}},
      {"recon.edge_fill", &P::recon_edge_fill, 0, 0, {"foreground", "free", "nearest"}},
      {"recon.survey_margin_m", &P::recon_survey_margin_m, 0, 100},
      {"recon.max_range_m", &P::recon_max_range_m, 0, 1e4},
      {"recon.descent_layers", &P::recon_descent_layers, 0, 20},
      {"recon.hold_every_frames", &P::recon_hold_every_frames, 0, 1000},
      {"recon.descent_clearance_m", &P::recon_descent_clearance_m, 0, 100},
      {"recon.descent_inflation_min_m", &P::recon_descent_inflation_min_m, 0, 20},
      {"sim.follower_lag_s", &P::follower_lag_s, 0, 10},
      {"sim.nav_guard", &P::nav_guard},
      {"sim.nav_margin_m", &P::nav_margin_m, 0, 10},
      {"sim.nav_range_m", &P::nav_range_m, 1, 100},
      {"eval.sample_density_per_m2", &P::sample_density_per_m2, 0, 1e4},
      {"eval.fine_voxel_m", &P::fine_voxel_m, 0.02, 2},
      {"eval.fine_tsdf", &P::fine_tsdf},
      {"eval.observable_open_sky", &P::observable_open_sky},
      {"plan.sweep_rounds", &P::sweep_rounds, 1, 3},
      {"plan.round_hold_every_frames", &P::round_hold_every_frames, 0, 1000},
      {"plan.inflation_voxels", &P::plan_inflation_voxels, 0, 20},
      {"plan.inflation_min_m", &P::plan_inflation_min_m, 0, 20},
      {"plan.sweep_inflation_voxels", &P::sweep_inflation_voxels, 0, 100},
      {"plan.gap_views", &P::gap_views},
      {"plan.shadow_undersides", &P::shadow_undersides},
      {"plan.shadow_depth_m", &P::shadow_depth_m, 0, 50},
      {"plan.gap_view_min_gain", &P::gap_view_min_gain, 0, 1},
      {"plan.gap_view_unknown_sight_m", &P::gap_view_unknown_sight_m, 0, 50},
      {"plan.gap_view_room_m", &P::gap_view_room_m, 0, 10},
      {"plan.view_lift_step_deg", &P::view_lift_step_deg, 0, 30},
      {"plan.view_incidence_margin_deg", &P::view_incidence_margin_deg, 0, 30},
      {"plan.prune_unique_fraction", &P::prune_unique_fraction, 0, 1},
      {"plan.task_selection", &P::task_selection, 0, 0, {"prune_then_gaps", "cover"}},
      {"plan.task_transit_s", &P::task_transit_s, 0, 600},
      {"plan.task_second_view", &P::task_second_view, 0, 1},
      {"vrp.iterations", &P::vrp_iterations, 1, 1e9},
      {"vrp.dynamics", &P::vrp_dynamics},
      {"vrp.time_limit_s", &P::vrp_time_limit_s, 0.0, 3600},
  };
  return f;
}

/// The JSON object holding `key` ("a.b" → j["a"]["b"]), created when `create`.
Json* slot(Json& j, const std::string& key, bool create) {
  Json* node = &j;
  std::stringstream ss(key);
  std::string part;
  std::vector<std::string> parts;
  while (std::getline(ss, part, '.')) parts.push_back(part);
  for (std::size_t i = 0; i < parts.size(); ++i) {
    if (!node->is_object()) return nullptr;
    if (!node->contains(parts[i])) {
      if (!create) return nullptr;
      (*node)[parts[i]] = i + 1 < parts.size() ? Json::object() : Json();
    }
    node = &(*node)[parts[i]];
  }
  return node;
}

void check_field(const Field& f, double value) {
  if (!(value >= f.min && value <= f.max)) {
    std::ostringstream msg;
    msg << "parameter '" << f.key << "' = " << value << " is out of range [" << f.min << ", "
        << f.max << "]";
    throw InputError(msg.str());
  }
}

/// Collects every leaf key of `j` ("a.b"), to find unknown ones.
void leaf_keys(const Json& j, const std::string& prefix, std::vector<std::string>& out) {
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string key = prefix.empty() ? it.key() : prefix + "." + it.key();
    if (it->is_object()) {
      leaf_keys(*it, key, out);
    } else {
      out.push_back(key);
    }
  }
}

}  // namespace

void validate_params(const PipelineParams& p) {
  for (const Field& f : fields()) {
    std::visit(
        [&](auto member) {
          using T = std::decay_t<decltype(std::declval<const PipelineParams&>().*member)>;
          if constexpr (std::is_same_v<T, std::string>) {
            bool ok = f.choices.empty();
            for (const auto& c : f.choices) ok |= c == p.*member;
            if (!ok) {
              std::string list;
              for (const auto& c : f.choices) list += (list.empty() ? "" : ", ") + c;
              throw InputError("parameter '" + std::string(f.key) + "' = '" + p.*member +
                               "': expected one of " + list);
            }
          } else if constexpr (!std::is_same_v<T, bool>) {
            check_field(f, static_cast<double>(p.*member));
          }
        },
        f.member);
  }
  if (!(p.theta_t_deg - p.view_incidence_margin_deg >= 1.0)) {
    std::ostringstream msg;
    msg << "parameter 'plan.view_incidence_margin_deg' = " << p.view_incidence_margin_deg
        << " leaves no incidence to plan with: 'theta_t_deg' = " << p.theta_t_deg
        << " must exceed it by at least 1 (lower the margin)";
    throw InputError(msg.str());
  }
}

void check_flag_range(std::string_view flag, std::string_view key, double value) {
  for (const Field& f : fields()) {
    if (key != f.key) continue;
    if (std::holds_alternative<bool PipelineParams::*>(f.member) ||
        std::holds_alternative<std::string PipelineParams::*>(f.member)) {
      break;
    }
    if (!(value >= f.min && value <= f.max)) {
      std::ostringstream msg;
      msg << flag << " " << value << ": must be in [" << f.min << ", " << f.max
          << "] (the config key '" << f.key << "')";
      throw InputError(msg.str());
    }
    return;
  }
  throw std::invalid_argument("check_flag_range: '" + std::string(key) +
                              "' is not a numeric parameter");
}

std::string dump_params_json(const PipelineParams& p) {
  Json j = Json::object();
  for (const Field& f : fields()) {
    Json* s = slot(j, f.key, true);
    std::visit([&](auto member) { *s = p.*member; }, f.member);
  }
  return j.dump(2) + "\n";
}

PipelineParams parse_params_json(const std::string& text, const std::string& source,
                                 PipelineParams base) {
  Json j;
  try {
    j = Json::parse(text);
  } catch (const Json::parse_error& e) {
    throw InputError("config '" + source + "': not valid JSON (" + e.what() + ")");
  }
  if (!j.is_object()) throw InputError("config '" + source + "': the top level must be an object");
  std::vector<std::string> keys;
  leaf_keys(j, "", keys);
  for (const auto& key : keys) {
    const Field* field = nullptr;
    for (const Field& f : fields()) {
      if (key == f.key) field = &f;
    }
    if (!field) {
      throw InputError("config '" + source + "': unknown key '" + key +
                       "' (run 'sweepmap config --dump' for the list)");
    }
    const Json& v = *slot(j, key, false);
    try {
      std::visit(
          [&](auto member) {
            using T = std::decay_t<decltype(std::declval<PipelineParams&>().*member)>;
            if constexpr (std::is_same_v<T, bool>) {
              if (!v.is_boolean()) throw InputError("expected true or false");
            } else if constexpr (std::is_same_v<T, std::string>) {
              if (!v.is_string()) throw InputError("expected a string");
            } else if constexpr (std::is_integral_v<T>) {
              if (!v.is_number_integer()) throw InputError("expected a whole number");
            } else {
              if (!v.is_number()) throw InputError("expected a number");
            }
            base.*member = v.get<T>();
          },
          field->member);
    } catch (const InputError& e) {
      throw InputError("config '" + source + "': key '" + key + "': " + e.what());
    }
  }
  try {
    validate_params(base);
  } catch (const InputError& e) {
    throw InputError("config '" + source + "': " + e.what());
  }
  return base;
}

PipelineParams load_params_json(const std::filesystem::path& path, PipelineParams base) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("config '" + path.string() + "': cannot be opened for reading");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_params_json(ss.str(), path.string(), base);
}

}  // namespace sweepmap
