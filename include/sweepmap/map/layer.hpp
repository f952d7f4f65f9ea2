#pragma once
/// \file
/// The sparse voxel layer: a hash map of fixed-size blocks (8³ voxels), each a dense array, so
/// memory follows the observed surface and the swept free space, never the bounding box.
/// Templated on the voxel type (TSDF, ESDF, ...).
///
/// Indexing: voxel g = floor(p / v_s) (integer, may be negative) has its centre at
/// (g + 0.5)·v_s; its block is g >> 3 (floor division) and its place in the block g & 7.

#include <sweepmap/core/types.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

namespace sweepmap::map {

/// Voxels per block side (blocks hold kBlockSide³ voxels).
inline constexpr int kBlockSide = 8;
inline constexpr int kBlockShift = 3;
inline constexpr int kBlockVoxels = kBlockSide * kBlockSide * kBlockSide;

/// Hash of a block (or voxel) index: three large odd multipliers, mixed.
struct IndexHash {
  std::size_t operator()(const Vec3i& i) const {
    const std::uint64_t h =
        static_cast<std::uint64_t>(static_cast<std::uint32_t>(i.x())) * 0x9E3779B185EBCA87ull ^
        static_cast<std::uint64_t>(static_cast<std::uint32_t>(i.y())) * 0xC2B2AE3D27D4EB4Full ^
        static_cast<std::uint64_t>(static_cast<std::uint32_t>(i.z())) * 0x165667B19E3779F9ull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};

/// Block index of a voxel index (floor division by kBlockSide).
inline Vec3i block_of_voxel(const Vec3i& g) {
  return Vec3i(g.x() >> kBlockShift, g.y() >> kBlockShift, g.z() >> kBlockShift);
}
/// Linear index of a voxel inside its block (x fastest).
inline int local_linear(int x, int y, int z) {
  return x + kBlockSide * (y + kBlockSide * z);
}
inline int local_linear(const Vec3i& g) {
  constexpr int m = kBlockSide - 1;
  return local_linear(g.x() & m, g.y() & m, g.z() & m);
}
/// Local (x, y, z) of a linear index.
inline Vec3i local_coords(int linear) {
  return Vec3i(linear % kBlockSide, (linear / kBlockSide) % kBlockSide,
               linear / (kBlockSide * kBlockSide));
}

/// A dense kBlockSide³ array of voxels.
template <typename VoxelT>
struct Block {
  std::array<VoxelT, kBlockVoxels> voxels{};
  VoxelT& at(int linear) { return voxels[linear]; }
  const VoxelT& at(int linear) const { return voxels[linear]; }
};

/// A sparse layer of blocks keyed by block index.
template <typename VoxelT>
class Layer {
 public:
  using BlockT = Block<VoxelT>;
  using Map = std::unordered_map<Vec3i, std::unique_ptr<BlockT>, IndexHash>;

  explicit Layer(double voxel_size_m = 0.2) : voxel_size_(voxel_size_m) {}

  double voxel_size() const { return voxel_size_; }
  double block_size() const { return voxel_size_ * kBlockSide; }

  /// Voxel containing point p.
  Vec3i voxel_index(const Vec3d& p) const {
    return Vec3i(static_cast<int>(std::floor(p.x() / voxel_size_)),
                 static_cast<int>(std::floor(p.y() / voxel_size_)),
                 static_cast<int>(std::floor(p.z() / voxel_size_)));
  }
  Vec3d voxel_center(const Vec3i& g) const {
    return (g.cast<double>() + Vec3d::Constant(0.5)) * voxel_size_;
  }
  /// Global voxel index of voxel `linear` in block `b`.
  static Vec3i global_voxel(const Vec3i& b, int linear) {
    return b * kBlockSide + local_coords(linear);
  }

  BlockT* find_block(const Vec3i& b) {
    const auto it = blocks_.find(b);
    return it == blocks_.end() ? nullptr : it->second.get();
  }
  const BlockT* find_block(const Vec3i& b) const {
    const auto it = blocks_.find(b);
    return it == blocks_.end() ? nullptr : it->second.get();
  }
  /// The block at b, created (voxels default-constructed) when absent. Not thread-safe.
  BlockT& allocate_block(const Vec3i& b) {
    auto& slot = blocks_[b];
    if (!slot) slot = std::make_unique<BlockT>();
    return *slot;
  }
  VoxelT* find_voxel(const Vec3i& g) {
    BlockT* block = find_block(block_of_voxel(g));
    return block ? &block->at(local_linear(g)) : nullptr;
  }
  const VoxelT* find_voxel(const Vec3i& g) const {
    const BlockT* block = find_block(block_of_voxel(g));
    return block ? &block->at(local_linear(g)) : nullptr;
  }
  bool erase_block(const Vec3i& b) { return blocks_.erase(b) > 0; }
  void clear() { blocks_.clear(); }

  std::size_t num_blocks() const { return blocks_.size(); }
  const Map& blocks() const { return blocks_; }
  Map& blocks() { return blocks_; }

  /// Block indices sorted (z, y, x): a deterministic order for files and meshes.
  std::vector<Vec3i> sorted_block_indices() const {
    std::vector<Vec3i> out;
    out.reserve(blocks_.size());
    for (const auto& [b, ptr] : blocks_) out.push_back(b);
    std::sort(out.begin(), out.end(), [](const Vec3i& a, const Vec3i& c) {
      if (a.z() != c.z()) return a.z() < c.z();
      if (a.y() != c.y()) return a.y() < c.y();
      return a.x() < c.x();
    });
    return out;
  }

  /// Approximate heap use: voxel arrays plus hash-map nodes and buckets.
  std::size_t memory_bytes() const {
    const std::size_t node = sizeof(typename Map::value_type) + 2 * sizeof(void*);
    return blocks_.size() * (sizeof(BlockT) + node) + blocks_.bucket_count() * sizeof(void*);
  }

 private:
  double voxel_size_;
  Map blocks_;
};

}  // namespace sweepmap::map
