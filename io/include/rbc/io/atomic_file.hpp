#pragma once
/// \file
/// \brief Files that are either complete or absent: write to a temporary, then rename.

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace rbc::io {

/// \brief Writes `text` to `path` atomically (temporary file in the same folder, fsync, rename).
/// Throws std::runtime_error naming the path on failure.
void write_text_atomic(const std::filesystem::path& path, std::string_view text);

/// \brief Why writing `path` just failed, for a message: "no space left on its file system
/// (N bytes free)", "the file-size limit (ulimit -f) was reached", or the system's reason
/// (errno), or "reason unknown".
[[nodiscard]] std::string write_failure_reason(const std::filesystem::path& path);

/// \brief Throws std::runtime_error ("cannot write WHAT: no space left on its file system
/// (N bytes free, about M needed)") unless the file system of `dir` has `bytes` free: for
/// files another library writes (deal.II's), checked before it starts.
void require_space(const std::filesystem::path& dir, std::uintmax_t bytes, const std::string& what);

/// \brief Writes pretty-printed JSON atomically.
void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& j);

}  // namespace rbc::io
