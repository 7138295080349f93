// File-system helpers every layer uses: atomic write-then-rename, content digests, clean-up of
// temporaries left by a killed run.
#pragma once

#include <cstddef>
#include <functional>
#include <iosfwd>
#include <string>

namespace s2m {

// Suffix of temporary files; anything in the workspace carrying it is never trusted.
inline constexpr const char* kTempMarker = ".s2m-tmp";

// Writes through `writer` into PATH.s2m-tmp.<pid>, flushes, fsyncs and renames onto PATH.
// On any exception the temporary is removed and PATH is untouched. Creates parent folders.
void atomic_write(const std::string& path, const std::function<void(std::ostream&)>& writer);
void atomic_write_text(const std::string& path, const std::string& text);

// SHA-256 of a file's bytes / of a string, as 64 lowercase hex digits. Throws IoError.
std::string sha256_file(const std::string& path);
std::string sha256_text(const std::string& text);
std::string sha256_bytes(const void* data, size_t size);

// Puts the file FROM at PATH as well (a hard link, else a copy), atomically as atomic_write
// does: PATH is whole or untouched. Throws IoError.
void atomic_link_or_copy(const std::string& from, const std::string& path);

// Removes every file under `dir` whose name carries kTempMarker, except those of a live writer
// (the PID in the name) other than this process; returns how many.
int remove_temporaries(const std::string& dir);

// Reads a whole file; throws IoError when it cannot.
std::string read_text_file(const std::string& path);

bool file_exists(const std::string& path);

}  // namespace s2m
