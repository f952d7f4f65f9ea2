#pragma once
/// \file
/// Map statistics and the versioned binary map file (`.smap`).
///
/// File layout, all little-endian:
///   "SWEEPMAP" (8 bytes) · u32 version (1) · u32 header bytes · u32 voxel kind (1 = TSDF) ·
///   u32 bytes per voxel (24) · u32 block side (8) · f64 voxel size · TSDF parameters ·
///   f64×3 origin offset · u64 block count · blocks (i32×3 index, then 512 voxels: f32 d,
///   f32 w, f32×3 direction sum, u16 best cosine, u16 best range cm) · u64 FNV-1a checksum of
///   everything before it.
/// Loading checks the magic, version, sizes, checksum and values, and throws InputError with
/// the file name and the problem for a truncated, corrupt or wrong-version file.

#include <sweepmap/map/tsdf.hpp>

#include <cstdint>
#include <filesystem>
#include <string>

namespace sweepmap::map {

inline constexpr std::uint32_t kMapFileVersion = 2;

/// A small summary of a TSDF map (DESIGN §2 definitions: surface |d| < v_s, free d > v_s).
struct MapStats {
  double voxel_size_m = 0.0;
  std::size_t blocks = 0;
  std::size_t voxels_observed = 0;   ///< w > 0
  std::size_t surface_voxels = 0;    ///< w > 0 and |d| < v_s
  std::size_t free_voxels = 0;       ///< w > 0 and d > v_s
  std::size_t best_view_voxels = 0;  ///< with a view within R in the best-view layer
  std::size_t bytes = 0;             ///< memory held by the layer
  Aabb observed_bounds_m;            ///< of the observed voxel centres, map frame
};

MapStats compute_stats(const TsdfMap& map);

/// Writes the map (atomically: temporary file, then rename).
void save_map(const TsdfMap& map, const std::filesystem::path& path);
/// Reads a map written by save_map. Throws InputError naming the file and the problem.
TsdfMap load_map(const std::filesystem::path& path);

/// The text (or, with `json`, a JSON object) that `sweepmap info MAP.smap` prints: file
/// version, voxel size, parameters and MapStats. Throws InputError like load_map.
std::string describe_map_file(const std::filesystem::path& path, bool json);

}  // namespace sweepmap::map
