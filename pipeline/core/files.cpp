#include "pipeline/core/files.h"

#include <fcntl.h>
#include <signal.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>

#include "pipeline/core/errors.h"

namespace fs = std::filesystem;

namespace s2m {

namespace {

void fsync_path(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

class Sha256 {
 public:
  Sha256() : ctx_(EVP_MD_CTX_new(), EVP_MD_CTX_free) {
    if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1) throw Error("SHA-256 unavailable");
  }
  void update(const void* data, size_t n) { EVP_DigestUpdate(ctx_.get(), data, n); }
  std::string hex() {
    std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
    unsigned int n = 0;
    EVP_DigestFinal_ex(ctx_.get(), md.data(), &n);
    static const char* kHex = "0123456789abcdef";
    std::string out;
    for (unsigned int i = 0; i < n; ++i) {
      out.push_back(kHex[md[i] >> 4]);
      out.push_back(kHex[md[i] & 15]);
    }
    return out;
  }

 private:
  std::unique_ptr<EVP_MD_CTX, decltype(&EVP_MD_CTX_free)> ctx_;
};

}  // namespace

// PATH's temporary name (PATH.s2m-tmp.<pid>), PATH's folder created.
std::string temporary_for(const std::string& path) {
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) {
    fs::create_directories(target.parent_path(), ec);
    if (ec) throw IoError(target.parent_path().string(), "cannot create folder: " + ec.message());
  }
  return path + kTempMarker + "." + std::to_string(::getpid());
}

void atomic_write(const std::string& path, const std::function<void(std::ostream&)>& writer) {
  const fs::path target(path);
  std::error_code ec;
  const std::string tmp = temporary_for(path);
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) throw IoError(path, std::string("cannot open for writing: ") + std::strerror(errno));
      writer(out);
      out.flush();
      if (!out) throw IoError(path, std::string("write failed: ") + (errno != 0 ? std::strerror(errno) : "disk full?"));
    }
    fsync_path(tmp);
    fs::rename(tmp, target, ec);
    if (ec) throw IoError(path, "cannot rename temporary into place: " + ec.message());
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

void atomic_write_text(const std::string& path, const std::string& text) {
  atomic_write(path, [&](std::ostream& out) { out << text; });
}

std::string sha256_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open for reading");
  Sha256 sha;
  std::vector<char> buffer(1 << 20);
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    sha.update(buffer.data(), static_cast<size_t>(in.gcount()));
  }
  if (in.bad()) throw IoError(path, "read failed");
  return sha.hex();
}

std::string sha256_text(const std::string& text) {
  Sha256 sha;
  sha.update(text.data(), text.size());
  return sha.hex();
}

std::string sha256_bytes(const void* data, size_t size) {
  Sha256 sha;
  sha.update(data, size);
  return sha.hex();
}

void atomic_link_or_copy(const std::string& from, const std::string& path) {
  const fs::path target(path);
  std::error_code ec;
  const std::string tmp = temporary_for(path);
  fs::remove(tmp, ec);
  fs::create_hard_link(from, tmp, ec);
  if (ec) {  // another file system, or one without links
    ec.clear();
    fs::copy_file(from, tmp, fs::copy_options::overwrite_existing, ec);
    if (ec) {
      fs::remove(tmp, ec);
      throw IoError(path, "cannot copy " + from + ": " + ec.message());
    }
  }
  fs::rename(tmp, target, ec);
  if (ec) {
    const std::string why = ec.message();
    fs::remove(tmp, ec);
    throw IoError(path, "cannot rename temporary into place: " + why);
  }
}

int remove_temporaries(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  int removed = 0;
  for (auto it = fs::recursive_directory_iterator(dir, ec); !ec && it != fs::recursive_directory_iterator();
       it.increment(ec)) {
    const std::string name = it->path().filename().string();
    const size_t marker = name.find(kTempMarker);
    if (!it->is_regular_file(ec) || marker == std::string::npos) continue;
    // PATH.s2m-tmp.<pid>: a live writer other than this process keeps its temporary.
    long pid = 0;
    const std::string suffix = name.substr(marker + std::string(kTempMarker).size());
    if (suffix.size() > 1 && suffix[0] == '.') pid = std::strtol(suffix.c_str() + 1, nullptr, 10);
    if (pid > 0 && pid != static_cast<long>(::getpid()) &&
        (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM)) {
      continue;
    }
    std::error_code rm;
    if (fs::remove(it->path(), rm)) ++removed;
  }
  return removed;
}

std::string read_text_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, file_exists(path) ? "cannot open for reading" : "no such file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

bool file_exists(const std::string& path) {
  std::error_code ec;
  return fs::is_regular_file(path, ec);
}

}  // namespace s2m
