#include <rbc/io/atomic_file.hpp>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <stdexcept>
#include <string>

#include <unistd.h>

namespace rbc::io {

std::string write_failure_reason(const std::filesystem::path& path) {
  const int err = errno;
  std::error_code ec;
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const auto space = std::filesystem::space(dir, ec);
  if (err == ENOSPC || (!ec && space.available < (1u << 16))) {
    return "no space left on its file system (" + std::to_string(ec ? 0 : space.available) + " bytes free)";
  }
  if (err == EFBIG) return "the file-size limit (ulimit -f) was reached";
  return err != 0 ? std::string(std::strerror(err)) : std::string("reason unknown");
}

void require_space(const std::filesystem::path& dir, std::uintmax_t bytes, const std::string& what) {
  std::error_code ec;
  const auto space = std::filesystem::space(dir, ec);
  if (!ec && space.available < bytes) {
    throw std::runtime_error("cannot write " + what + ": no space left on its file system (" +
                             std::to_string(space.available) + " bytes free, about " + std::to_string(bytes) +
                             " needed)");
  }
}

void write_text_atomic(const std::filesystem::path& path, std::string_view text) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  errno = 0;
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (f == nullptr) throw std::runtime_error("cannot write " + tmp.string() + ": " + write_failure_reason(tmp));
  const bool ok =
      std::fwrite(text.data(), 1, text.size(), f) == text.size() && std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
  const std::string why = ok ? std::string() : write_failure_reason(tmp);
  const bool closed = std::fclose(f) == 0;
  if (!ok || !closed) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);  // no partial file left behind
    throw std::runtime_error("cannot write " + path.string() + ": " + (ok ? write_failure_reason(tmp) : why));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error("cannot rename " + tmp.string() + " to " + path.string() + ": " + ec.message());
}

void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& j) {
  write_text_atomic(path, j.dump(2) + "\n");
}

}  // namespace rbc::io
