// The dashboard's pages, scripts and style sheet, compiled into the binary from
// dashboard/assets (embed_assets.cmake): the HTTP server serves them, the report writer
// inlines them. No file is read at run time.
#pragma once
#include <cstddef>
#include <string>

namespace safescad::dashboard {

/// One embedded file.
struct Asset {
  const char* path;  // URL path, e.g. "/assets/plot.js"
  const char* content_type;
  const char* data;
  size_t size;
};
/// The embedded asset at `path` (null: none).
const Asset* find_asset(const std::string& path) noexcept;

}  // namespace safescad::dashboard
