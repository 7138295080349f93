#include "stages/initial_alignment/feature_file.h"

#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>

#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "stages/initial_alignment/matching.h"

namespace s2m::align {

namespace {

constexpr char kMagic[] = "scan2mesh features 1\n";

template <class T>
void put_array(std::ostream& out, const std::vector<T>& values) {
  const uint64_t n = values.size();
  out.write(reinterpret_cast<const char*>(&n), sizeof n);
  if (n > 0)
    out.write(reinterpret_cast<const char*>(values.data()), static_cast<std::streamsize>(n * sizeof(T)));
}

// Reads from a byte buffer, failing with the file's name when it runs out.
class Reader {
 public:
  Reader(const std::string& path, std::string bytes) : path_(path), bytes_(std::move(bytes)) {}

  template <class T>
  T value() {
    T v;
    take(&v, sizeof v);
    return v;
  }

  template <class T>
  std::vector<T> array() {
    const uint64_t n = value<uint64_t>();
    if (n > (bytes_.size() - at_) / sizeof(T)) throw IoError(path_, "cut short (an array runs past the end)");
    std::vector<T> out(n);
    if (n > 0) take(out.data(), n * sizeof(T));
    return out;
  }

  void expect(const char* text, size_t size) {
    if (bytes_.compare(at_, size, text, size) != 0) throw IoError(path_, "not a scan2mesh features file");
    at_ += size;
  }

  std::string line() {
    const size_t end = bytes_.find('\n', at_);
    if (end == std::string::npos) throw IoError(path_, "cut short");
    std::string out = bytes_.substr(at_, end - at_);
    at_ = end + 1;
    return out;
  }

  bool at_end() const { return at_ == bytes_.size(); }

 private:
  void take(void* out, size_t size) {
    if (size > bytes_.size() - at_) throw IoError(path_, "cut short");
    std::memcpy(out, bytes_.data() + at_, size);
    at_ += size;
  }

  std::string path_;
  std::string bytes_;
  size_t at_ = 0;
};

}  // namespace

void write_scan_features(const std::string& path, const ScanFeatures& f, const std::string& key) {
  atomic_write(path, [&](std::ostream& out) {
    out.write(kMagic, sizeof kMagic - 1);
    out << key << '\n';
    put_array(out, f.keypoint_indices);
    put_array(out, f.keypoints);
    put_array(out, f.keypoint_normals);
    const uint8_t has_descriptors = f.descriptors ? 1 : 0;
    out.write(reinterpret_cast<const char*>(&has_descriptors), 1);
    put_array(out, f.feature_points);
    put_array(out, f.feature_normals);
    put_array(out, f.descriptors ? f.descriptors->descriptors() : std::vector<FpfhDescriptor>());
    put_array(out, f.verify_points);
    put_array(out, f.verify_normals);
    out.write(reinterpret_cast<const char*>(&f.plane_noise), sizeof f.plane_noise);
  });
}

ScanFeatures read_scan_features(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, file_exists(path) ? "cannot open for reading" : "no such file");
  Reader r(path, std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()));
  r.expect(kMagic, sizeof kMagic - 1);
  r.line();  // the key
  ScanFeatures f;
  f.keypoint_indices = r.array<int>();
  f.keypoints = r.array<Eigen::Vector3f>();
  f.keypoint_normals = r.array<Eigen::Vector3f>();
  const bool has_descriptors = r.value<uint8_t>() != 0;
  f.feature_points = r.array<Eigen::Vector3f>();
  f.feature_normals = r.array<Eigen::Vector3f>();
  std::vector<FpfhDescriptor> descriptors = r.array<FpfhDescriptor>();
  f.verify_points = r.array<Eigen::Vector3f>();
  f.verify_normals = r.array<Eigen::Vector3f>();
  f.plane_noise = r.value<double>();
  if (!r.at_end()) throw IoError(path, "unexpected bytes after the features");
  if (f.keypoints.size() != f.keypoint_indices.size() || f.keypoint_normals.size() != f.keypoints.size() ||
      f.feature_points.size() != descriptors.size() || f.feature_normals.size() != descriptors.size() ||
      f.verify_normals.size() != f.verify_points.size())
    throw IoError(path, "arrays of different lengths");
  if (has_descriptors) f.descriptors = std::make_shared<const DescriptorIndex>(std::move(descriptors));
  return f;
}

std::string read_scan_features_key(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string magic(sizeof kMagic - 1, '\0');
  if (!in.read(magic.data(), static_cast<std::streamsize>(magic.size())) || magic != kMagic) return "";
  std::string key;
  std::getline(in, key);
  return in ? key : "";
}

}  // namespace s2m::align
