#pragma once
/// \file
/// Outputs are written to a temporary file beside the target and renamed over it, so a reader
/// never sees a half-written file and a failure leaves the old file (or none) in place.

#include <filesystem>
#include <functional>
#include <string>
#include <string_view>

namespace sweepmap::io {

/// Calls `write(tmp)` with a temporary path in the same directory (same extension as `target`,
/// so format-by-extension writers work), then renames it to `target`. Removes the temporary file
/// and rethrows when `write` throws. Throws InputError when the directory does not exist or is
/// not writable.
void write_atomically(const std::filesystem::path& target,
                      const std::function<void(const std::filesystem::path& tmp)>& write);

/// Writes `content` to `target` atomically.
void write_text_file(const std::filesystem::path& target, std::string_view content);

/// Creates `dir` (and parents) for outputs; throws InputError naming it when that fails.
void ensure_output_dir(const std::filesystem::path& dir);

}  // namespace sweepmap::io
