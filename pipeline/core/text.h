// Small text helpers shared by the file readers: whitespace splitting and file extensions.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace s2m {

// Space, tab, CR, vertical tab or form feed (not newline: readers split lines first).
inline bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

// The words of one line, split at runs of is_space characters. Views into `line`.
std::vector<std::string_view> split_words(std::string_view line);

// The extension of a path, lower case, with its dot (".ply"), or "".
std::string lower_extension(const std::string& path);

}  // namespace s2m
