// Shared pieces of the fuzz targets (fuzz/targets/*.cpp). Each target feeds one parser of
// outside input and treats the parser's documented refusal (StartupError, SpecError, an
// error Result) as the right answer; anything else that escapes - another exception type
// (an error that does not name the file and field), a crash, a hang, a sanitizer report -
// is a finding.
#pragma once
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <string>
#include <string_view>
#include <typeinfo>

namespace safescad::fuzz {

inline std::string_view as_text(const uint8_t* data, size_t size) {
  return {reinterpret_cast<const char*>(data), size};
}

/// For loaders that only take a path: the input written to one file per process
/// (rewritten on every call; /dev/shm when it exists, so no disk traffic).
inline const std::string& input_file(std::string_view data, const char* suffix) {
  static const std::string path = [suffix] {
    const char* dir = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    return std::string(dir) + "/safescad-fuzz-" + std::to_string(getpid()) + suffix;
  }();
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
  return path;
}

[[noreturn]] inline void finding(const char* what, const char* detail) {
  std::fprintf(stderr, "FINDING: %s: %s\n", what, detail);
  std::abort();
}

/// Runs fn; `Refusal` is the parser's clear "bad input" answer. Any other std::exception
/// is reported with its type and message and aborts (libFuzzer keeps the input).
template <class Refusal, class Fn>
void refuse_cleanly(Fn&& fn) {
  try {
    fn();
  } catch (const Refusal&) {
  } catch (const std::exception& e) {
    finding(typeid(e).name(), e.what());
  }
}

}  // namespace safescad::fuzz
