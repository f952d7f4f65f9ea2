#include <sweepmap/core/error.hpp>
#include <sweepmap/io/atomic_file.hpp>

#include <unistd.h>

#include <atomic>
#include <fstream>
#include <system_error>

namespace sweepmap::io {
namespace fs = std::filesystem;

void ensure_output_dir(const fs::path& dir) {
  if (dir.empty()) return;
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec || !fs::is_directory(dir)) {
    throw InputError("output directory '" + dir.string() + "': cannot be created (" +
                     (ec ? ec.message() : std::string("a file of that name exists")) + ")");
  }
}

void write_atomically(const fs::path& target, const std::function<void(const fs::path&)>& write) {
  static std::atomic<unsigned> counter{0};
  const fs::path dir = target.has_parent_path() ? target.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError("output '" + target.string() + "': directory '" + dir.string() +
                     "' does not exist");
  }
  std::string name(1, '.');
  name.append(target.stem().string());
  name.append(".tmp");
  name.append(std::to_string(::getpid()));
  name.push_back('_');
  name.append(std::to_string(counter++));
  name.append(target.extension().string());
  const fs::path tmp = dir / name;
  try {
    write(tmp);
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
  if (!fs::exists(tmp, ec)) {
    throw InternalError("output '" + target.string() + "': the writer produced no file");
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    fs::remove(tmp, ec);
    throw InputError("output '" + target.string() + "': cannot be written (" + ec.message() + ")");
  }
}

void write_text_file(const fs::path& target, std::string_view content) {
  write_atomically(target, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.close();
    if (!out) throw InputError("output '" + target.string() + "': write failed (disk full?)");
  });
}

}  // namespace sweepmap::io
