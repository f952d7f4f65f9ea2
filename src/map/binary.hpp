#pragma once
// Private helpers of the map module: little-endian byte buffers and atomic file writes.
#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>

namespace sweepmap::map::detail {

template <typename T>
T byteswap_if_big(T value) {
  static_assert(std::is_trivially_copyable_v<T>);
  if constexpr (std::endian::native == std::endian::big && sizeof(T) > 1) {
    unsigned char b[sizeof(T)];
    std::memcpy(b, &value, sizeof(T));
    for (std::size_t i = 0; i < sizeof(T) / 2; ++i) std::swap(b[i], b[sizeof(T) - 1 - i]);
    std::memcpy(&value, b, sizeof(T));
  }
  return value;
}

/// Appends `value` in little-endian byte order.
template <typename T>
void put(std::string& out, T value) {
  value = byteswap_if_big(value);
  out.append(reinterpret_cast<const char*>(&value), sizeof(T));
}

/// Reads little-endian values from a byte buffer; every read is bounds-checked.
class Reader {
 public:
  Reader(std::string_view data, std::string what) : data_(data), what_(std::move(what)) {}
  template <typename T>
  T get(const char* field) {
    if (pos_ + sizeof(T) > data_.size()) {
      throw InputError(what_ + ": file ends inside '" + field + "' at byte " +
                       std::to_string(pos_) + " (truncated file; write it again)");
    }
    T value;
    std::memcpy(&value, data_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return byteswap_if_big(value);
  }
  std::size_t position() const { return pos_; }
  std::size_t remaining() const { return data_.size() - pos_; }

 private:
  std::string_view data_;
  std::string what_;
  std::size_t pos_ = 0;
};

/// FNV-1a 64-bit hash (the map file's checksum).
inline std::uint64_t fnv1a64(std::string_view data) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const unsigned char c : data) {
    h ^= c;
    h *= 0x100000001b3ull;
  }
  return h;
}

/// Writes `bytes` to `path` atomically (temporary file beside it, then rename).
inline void write_file_atomic(const std::filesystem::path& path, std::string_view bytes) {
  io::write_text_file(path, bytes);
}

}  // namespace sweepmap::map::detail
