// The .smap file: header, blocks, checksum; and MapStats.
#include <sweepmap/core/error.hpp>
#include <sweepmap/map/map_file.hpp>

#include "binary.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>

namespace sweepmap::map {
namespace {

constexpr char kMagic[8] = {'S', 'W', 'E', 'E', 'P', 'M', 'A', 'P'};
constexpr std::uint32_t kVoxelKindTsdf = 1;
constexpr std::uint32_t kVoxelBytes = 24;
constexpr std::size_t kBlockBytes = 12 + kBlockVoxels * kVoxelBytes;

std::string file_label(const std::filesystem::path& path) {
  return "map file '" + path.string() + "'";
}

void put_params(std::string& out, const TsdfParams& p) {
  detail::put(out, p.truncation_voxels);
  detail::put(out, static_cast<std::uint8_t>(p.weight_model));
  detail::put(out, static_cast<std::uint8_t>(p.weight_dropoff));
  detail::put(out, static_cast<std::uint8_t>(p.carve_free_space));
  detail::put(out, static_cast<std::uint8_t>(p.incidence_weighting));
  detail::put(out, static_cast<std::int32_t>(p.carve_stride_px));
  detail::put(out, p.max_weight);
  detail::put(out, p.max_range_m);
  detail::put(out, p.best_view_range_m);
  detail::put(out, p.best_view_band_voxels);
  detail::put(out, p.no_hit_range_m);
  detail::put(out, p.no_hit_floor_z_m);
}

struct Header {
  std::uint32_t version = 0;
  TsdfParams params;
  Vec3d origin = Vec3d::Zero();
  std::uint64_t blocks = 0;
  std::size_t header_bytes = 0;
};

/// Reads and checks the header; `data` is the whole file.
Header read_header(std::string_view data, const std::filesystem::path& path) {
  const std::string what = file_label(path);
  if (data.size() < 8 || std::memcmp(data.data(), kMagic, 8) != 0) {
    throw InputError(what +
                     " is not a sweepmap map (no SWEEPMAP signature); write maps with "
                     "'sweepmap map'");
  }
  detail::Reader r(data.substr(8), what);
  Header h;
  h.version = r.get<std::uint32_t>("version");
  if (h.version != kMapFileVersion) {
    throw InputError(what + " has format version " + std::to_string(h.version) +
                     ", this sweepmap reads version " + std::to_string(kMapFileVersion) +
                     "; rebuild the map with this version");
  }
  const auto header_bytes = r.get<std::uint32_t>("header bytes");
  const auto kind = r.get<std::uint32_t>("voxel kind");
  const auto voxel_bytes = r.get<std::uint32_t>("voxel bytes");
  const auto side = r.get<std::uint32_t>("block side");
  if (kind != kVoxelKindTsdf || voxel_bytes != kVoxelBytes || side != kBlockSide) {
    throw InputError(what + " holds voxel kind " + std::to_string(kind) + " (" +
                     std::to_string(voxel_bytes) + " bytes, blocks of " + std::to_string(side) +
                     "^3); this sweepmap reads TSDF voxels of 24 bytes in blocks of 8^3");
  }
  TsdfParams& p = h.params;
  p.voxel_size_m = r.get<double>("voxel size");
  p.truncation_voxels = r.get<double>("truncation");
  const auto model = r.get<std::uint8_t>("weight model");
  p.weight_dropoff = r.get<std::uint8_t>("weight dropoff") != 0;
  p.carve_free_space = r.get<std::uint8_t>("carve free space") != 0;
  p.incidence_weighting = r.get<std::uint8_t>("incidence weighting") != 0;
  p.carve_stride_px = r.get<std::int32_t>("carve stride");
  p.max_weight = r.get<double>("max weight");
  p.max_range_m = r.get<double>("max range");
  p.best_view_range_m = r.get<double>("best-view range");
  p.best_view_band_voxels = r.get<double>("best-view band");
  p.no_hit_range_m = r.get<double>("no-hit range");
  p.no_hit_floor_z_m = r.get<double>("no-hit floor");
  for (int k = 0; k < 3; ++k) h.origin[k] = r.get<double>("origin");
  h.blocks = r.get<std::uint64_t>("block count");
  h.header_bytes = 8 + r.position();
  if (header_bytes != h.header_bytes) {
    throw InputError(what + " is corrupt: header size " + std::to_string(header_bytes) +
                     " bytes, expected " + std::to_string(h.header_bytes));
  }
  if (model > 1)
    throw InputError(what + " is corrupt: unknown weight model " + std::to_string(model));
  p.weight_model = static_cast<WeightModel>(model);
  const bool sane = std::isfinite(p.voxel_size_m) && p.voxel_size_m > 0.0 &&
                    std::isfinite(p.truncation_voxels) && p.truncation_voxels >= 1.0 &&
                    p.max_weight > 0.0 && p.max_range_m > 0.0 && p.best_view_range_m >= 0.0 &&
                    p.best_view_range_m <= 655.0 && p.no_hit_range_m >= 0.0 &&
                    !std::isnan(p.no_hit_floor_z_m) && h.origin.allFinite();
  if (!sane) throw InputError(what + " is corrupt: impossible header values");
  return h;
}

}  // namespace

MapStats compute_stats(const TsdfMap& map) {
  MapStats s;
  const double v = map.voxel_size();
  s.voxel_size_m = v;
  s.blocks = map.layer().num_blocks();
  s.bytes = map.layer().memory_bytes();
  for (const auto& [b, block] : map.layer().blocks()) {
    for (int li = 0; li < kBlockVoxels; ++li) {
      const TsdfVoxel& vox = block->at(li);
      if (!vox.observed()) continue;
      ++s.voxels_observed;
      if (std::abs(vox.distance_m) < v) ++s.surface_voxels;
      if (vox.distance_m > v) ++s.free_voxels;
      if (vox.has_best_view()) ++s.best_view_voxels;
      s.observed_bounds_m.extend(map.layer().voxel_center(TsdfLayer::global_voxel(b, li)));
    }
  }
  return s;
}

void save_map(const TsdfMap& map, const std::filesystem::path& path) {
  std::string out(kMagic, 8);
  detail::put(out, kMapFileVersion);
  const std::size_t header_size_at = out.size();
  detail::put(out, std::uint32_t{0});  // patched below
  detail::put(out, kVoxelKindTsdf);
  detail::put(out, kVoxelBytes);
  detail::put(out, static_cast<std::uint32_t>(kBlockSide));
  detail::put(out, map.params().voxel_size_m);
  put_params(out, map.params());
  for (int k = 0; k < 3; ++k) detail::put(out, map.origin_m[k]);
  const std::vector<Vec3i> blocks = map.layer().sorted_block_indices();
  detail::put(out, static_cast<std::uint64_t>(blocks.size()));
  const auto header_bytes = static_cast<std::uint32_t>(out.size());
  std::string patch;
  detail::put(patch, header_bytes);
  out.replace(header_size_at, 4, patch);
  out.reserve(out.size() + blocks.size() * kBlockBytes + 8);
  for (const Vec3i& b : blocks) {
    for (int k = 0; k < 3; ++k) detail::put(out, static_cast<std::int32_t>(b[k]));
    const auto* block = map.layer().find_block(b);
    for (const TsdfVoxel& vox : block->voxels) {
      detail::put(out, vox.distance_m);
      detail::put(out, vox.weight);
      for (int k = 0; k < 3; ++k) detail::put(out, vox.direction_sum[k]);
      detail::put(out, vox.best_cos_q);
      detail::put(out, vox.best_range_cm);
    }
  }
  detail::put(out, detail::fnv1a64(out));
  detail::write_file_atomic(path, out);
}

TsdfMap load_map(const std::filesystem::path& path) {
  const std::string what = file_label(path);
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError("cannot open " + what + ": no such file or not readable");
  std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) throw InputError("cannot read " + what);
  const Header h = read_header(data, path);
  const std::uint64_t max_blocks = (data.size() - h.header_bytes) / kBlockBytes;
  if (h.blocks > max_blocks || h.header_bytes + h.blocks * kBlockBytes + 8 > data.size()) {
    throw InputError(what + " is truncated: it declares " + std::to_string(h.blocks) +
                     " blocks but holds " + std::to_string(data.size()) + " bytes; write it again");
  }
  const std::size_t expected = h.header_bytes + h.blocks * kBlockBytes + 8;
  if (data.size() != expected) {
    throw InputError(what + " is corrupt: " + std::to_string(data.size() - expected) +
                     " unexpected bytes after the last block");
  }
  std::uint64_t stored;
  std::memcpy(&stored, data.data() + expected - 8, 8);
  stored = detail::byteswap_if_big(stored);
  if (stored != detail::fnv1a64(std::string_view(data).substr(0, expected - 8))) {
    throw InputError(what + " is corrupt: checksum mismatch (the file was damaged or edited)");
  }
  TsdfMap map(h.params);
  map.origin_m = h.origin;
  detail::Reader r(std::string_view(data).substr(h.header_bytes, expected - 8 - h.header_bytes),
                   what);
  for (std::uint64_t i = 0; i < h.blocks; ++i) {
    Vec3i b;
    for (int k = 0; k < 3; ++k) b[k] = r.get<std::int32_t>("block index");
    if (map.layer().find_block(b)) {
      throw InputError(what + " is corrupt: block (" + std::to_string(b.x()) + ", " +
                       std::to_string(b.y()) + ", " + std::to_string(b.z()) + ") appears twice");
    }
    auto& block = map.layer().allocate_block(b);
    for (TsdfVoxel& vox : block.voxels) {
      vox.distance_m = r.get<float>("voxel distance");
      vox.weight = r.get<float>("voxel weight");
      for (int k = 0; k < 3; ++k) vox.direction_sum[k] = r.get<float>("voxel direction");
      vox.best_cos_q = r.get<std::uint16_t>("voxel best cosine");
      vox.best_range_cm = r.get<std::uint16_t>("voxel best range");
      if (!std::isfinite(vox.distance_m) || !std::isfinite(vox.weight) || vox.weight < 0.f) {
        throw InputError(what + " is corrupt: voxel with non-finite distance or weight");
      }
    }
  }
  return map;
}

std::string describe_map_file(const std::filesystem::path& path, bool json) {
  const TsdfMap map = load_map(path);
  const MapStats s = compute_stats(map);
  const TsdfParams& p = map.params();
  std::error_code ec;
  const auto file_bytes = std::filesystem::file_size(path, ec);
  auto vec = [](const Vec3d& x) { return nlohmann::json::array({x.x(), x.y(), x.z()}); };
  const Aabb& b = s.observed_bounds_m;
  if (json) {
    nlohmann::json j;
    j["file"] = path.string();
    j["format"] = "smap";
    j["version"] = kMapFileVersion;
    j["file_bytes"] = ec ? 0 : file_bytes;
    j["voxel_size_m"] = p.voxel_size_m;
    j["block_side_voxels"] = kBlockSide;
    j["truncation_m"] = p.truncation_m();
    j["weight_model"] = p.weight_model == WeightModel::Constant ? "constant" : "inverse_square";
    j["max_weight"] = p.max_weight;
    j["max_range_m"] = p.max_range_m;
    j["best_view_range_m"] = p.best_view_range_m;
    j["origin_offset_m"] = vec(map.origin_m);
    j["blocks"] = s.blocks;
    j["voxels_observed"] = s.voxels_observed;
    j["surface_voxels"] = s.surface_voxels;
    j["free_voxels"] = s.free_voxels;
    j["best_view_voxels"] = s.best_view_voxels;
    j["memory_bytes"] = s.bytes;
    if (!b.empty()) {
      j["bounds_min_m"] = vec(b.min + map.origin_m);
      j["bounds_max_m"] = vec(b.max + map.origin_m);
    }
    return j.dump(2) + "\n";
  }
  std::ostringstream o;
  char line[256];
  o << path.string() << " (sweepmap map, version " << kMapFileVersion << ")\n";
  std::snprintf(line, sizeof line, "  voxel       %.3f m, blocks of %d^3, truncation %.3f m\n",
                p.voxel_size_m, kBlockSide, p.truncation_m());
  o << line;
  std::snprintf(line, sizeof line, "  blocks      %zu (%.1f MB in memory, %.1f MB on disk)\n",
                s.blocks, s.bytes / 1e6, ec ? 0.0 : file_bytes / 1e6);
  o << line;
  std::snprintf(line, sizeof line, "  observed    %zu voxels: %zu surface, %zu free\n",
                s.voxels_observed, s.surface_voxels, s.free_voxels);
  o << line;
  std::snprintf(line, sizeof line, "  best view   %zu voxels seen within R = %.2f m\n",
                s.best_view_voxels, p.best_view_range_m);
  o << line;
  if (!b.empty()) {
    const Vec3d lo = b.min + map.origin_m, hi = b.max + map.origin_m;
    std::snprintf(line, sizeof line, "  bounds      [%.2f, %.2f, %.2f] .. [%.2f, %.2f, %.2f] m\n",
                  lo.x(), lo.y(), lo.z(), hi.x(), hi.y(), hi.z());
    o << line;
  }
  return o.str();
}

}  // namespace sweepmap::map
