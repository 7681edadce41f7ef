#pragma once
/// \file
/// \brief Files that are either complete or absent: write to a temporary, then rename.

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string_view>

namespace rbc::io {

/// \brief Writes `text` to `path` atomically (temporary file in the same folder, fsync, rename).
/// Throws std::runtime_error naming the path on failure.
void write_text_atomic(const std::filesystem::path& path, std::string_view text);

/// \brief Writes pretty-printed JSON atomically.
void write_json_atomic(const std::filesystem::path& path, const nlohmann::json& j);

}  // namespace rbc::io
