#include "capture/calibration.h"

#include <toml++/toml.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <set>
#include <sstream>

#include "ik/bvh.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------
// TOML

const char* const kCameraKeys[] = {"name",     "size",        "matrix", "distortions",
                                   "rotation", "translation", "fisheye"};

// Image sides above this are a broken file, not a camera.
constexpr int kMaxImageSide = 100000;

// A pixel count read from an OpenCV file (a real number there), or 0 (rejected by
// ValidateCamera) when it is out of range.
int ImageSide(double v) {
  return std::isfinite(v) && v >= 1 && v <= kMaxImageSide ? static_cast<int>(std::lround(v)) : 0;
}

int LineOf(const toml::node& node) { return static_cast<int>(node.source().begin.line); }

std::string FormatNumber(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

// A numeric table field read as rows x cols (cols == 0: a flat list of any length), with the
// line and shape it had in the file for error messages.
struct Numbers {
  std::vector<double> values;
  int rows = 0;
  int cols = 0;  // 0 for a flat list
  int line = 0;
};

class CameraTable {
 public:
  CameraTable(const toml::table& table, std::string key, const std::string& source)
      : table_(table), key_(std::move(key)), source_(source), line_(LineOf(table)) {
    camera_.name = key_;
    if (const toml::node* n = table_.get("name")) {
      if (!n->is_string()) Fail(*n, "name", "expected a string");
      camera_.name = n->as_string()->get();
    }
  }

  [[noreturn]] void Fail(const toml::node& node, const std::string& field,
                         const std::string& problem) const {
    throw InputError(source_, LineOf(node),
                     "camera '" + camera_.name + "': " + field + ": " + problem);
  }
  [[noreturn]] void FailMissing(const std::string& field) const {
    throw InputError(source_, line_, "camera '" + camera_.name + "': " + field + ": missing");
  }

  double Number(const toml::node& node, const std::string& field) const {
    if (!node.is_number()) Fail(node, field, "'" + Describe(node) + "' is not a number");
    // (toml++'s value<double>() refuses integers a double cannot hold exactly.)
    if (const auto* i = node.as_integer()) return static_cast<double>(i->get());
    return node.as_floating_point()->get();
  }

  // A flat list or a list of lists of numbers.
  Numbers Read(const std::string& field) const {
    const toml::node* node = table_.get(field);
    if (!node) FailMissing(field);
    const toml::array* array = node->as_array();
    if (!array) Fail(*node, field, "expected an array of numbers");
    Numbers out;
    out.line = LineOf(*node);
    const bool nested = !array->empty() && (*array)[0].is_array();
    if (!nested) {
      for (const toml::node& v : *array) out.values.push_back(Number(v, field));
      out.rows = static_cast<int>(array->size());
      return out;
    }
    out.rows = static_cast<int>(array->size());
    out.cols = static_cast<int>((*array)[0].as_array()->size());
    if (out.cols == 0) Fail(*node, field, "empty rows");
    for (const toml::node& row_node : *array) {
      const toml::array* row = row_node.as_array();
      if (!row) Fail(row_node, field, "mixes numbers and rows");
      if (static_cast<int>(row->size()) != out.cols) {
        Fail(row_node, field,
             "rows of different lengths (" + std::to_string(out.cols) + " and " +
                 std::to_string(row->size()) + ")");
      }
      for (const toml::node& v : *row) out.values.push_back(Number(v, field));
    }
    return out;
  }

  static std::string Shape(const Numbers& n) {
    return n.cols == 0 ? std::to_string(n.rows) + " numbers"
                       : std::to_string(n.rows) + "x" + std::to_string(n.cols);
  }

  // Three numbers as [a, b, c] or [[a], [b], [c]] (numpy column vectors, as some Pose2Sim
  // files have them).
  Eigen::Vector3d Vector3(const std::string& field) const {
    const Numbers n = Read(field);
    const bool flat = n.cols == 0 && n.rows == 3;
    const bool column = n.cols == 1 && n.rows == 3;
    if (!flat && !column) {
      throw InputError(
          source_, n.line,
          "camera '" + camera_.name + "': " + field + ": expected 3 numbers, got " + Shape(n));
    }
    return Eigen::Vector3d(n.values[0], n.values[1], n.values[2]);
  }

  Camera Parse(const CalibrationOptions& options) {
    Camera& c = camera_;
    // size
    const Numbers size = Read("size");
    if (size.cols != 0 || size.rows != 2) {
      throw InputError(
          source_, size.line,
          "camera '" + c.name + "': size: expected [width, height], got " + Shape(size));
    }
    for (double v : size.values) {
      if (!std::isfinite(v) || v != std::floor(v) || v < 1 || v > kMaxImageSide) {
        throw InputError(source_, size.line,
                         "camera '" + c.name + "': size: '" + FormatNumber(v) +
                             "' is not a whole number of pixels in 1.." +
                             std::to_string(kMaxImageSide));
      }
    }
    c.width = static_cast<int>(size.values[0]);
    c.height = static_cast<int>(size.values[1]);
    // matrix
    const Numbers m = Read("matrix");
    if (m.rows != 3 || m.cols != 3) {
      throw InputError(source_, m.line,
                       "camera '" + c.name + "': matrix: expected 3x3, got " + Shape(m));
    }
    for (int i = 0; i < 9; ++i) {
      if (!std::isfinite(m.values[i])) {
        throw InputError(source_, m.line,
                         "camera '" + c.name + "': matrix: row " + std::to_string(i / 3 + 1) +
                             ", column " + std::to_string(i % 3 + 1) + " is not finite");
      }
    }
    c.fx = m.values[0];
    c.cx = m.values[2];
    c.fy = m.values[4];
    c.cy = m.values[5];
    if (std::abs(m.values[1]) > 1e-9 * std::abs(c.fx) || m.values[3] != 0.0 || m.values[6] != 0.0 ||
        m.values[7] != 0.0 || m.values[8] != 1.0) {
      throw InputError(source_, m.line,
                       "camera '" + c.name +
                           "': matrix: expected [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] "
                           "(skew and other forms are not supported)");
    }
    if (c.fx <= 0.0 || c.fy <= 0.0) {
      throw InputError(source_, m.line,
                       "camera '" + c.name + "': matrix: focal length (" + FormatNumber(c.fx) +
                           ", " + FormatNumber(c.fy) + ") is not positive");
    }
    // fisheye
    if (const toml::node* f = table_.get("fisheye")) {
      if (!f->is_boolean()) Fail(*f, "fisheye", "expected true or false");
      c.fisheye = f->as_boolean()->get();
    }
    // distortions (optional: none means no distortion)
    if (table_.get("distortions")) {
      const Numbers d = Read("distortions");
      if (d.cols != 0 && d.cols != 1) {
        throw InputError(
            source_, d.line,
            "camera '" + c.name + "': distortions: expected a list of numbers, got " + Shape(d));
      }
      c.num_distortion = static_cast<int>(d.values.size());
      if (c.num_distortion < 4 || c.num_distortion > (c.fisheye ? 4 : 5)) {
        throw InputError(source_, d.line,
                         "camera '" + c.name + "': distortions: expected " +
                             (c.fisheye ? std::string("4 (fisheye k1..k4)")
                                        : std::string("4 or 5 (k1, k2, p1, p2[, k3])")) +
                             ", got " + std::to_string(c.num_distortion));
      }
      std::copy(d.values.begin(), d.values.end(), c.distortion.begin());
    } else {
      c.num_distortion = c.fisheye ? 4 : 5;
    }
    // rotation: Rodrigues (3 numbers) or a 3x3 matrix
    {
      const Numbers r = Read("rotation");
      if (r.rows == 3 && r.cols == 3) {
        Eigen::Matrix3d R;
        for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = r.values[i];
        if (!R.allFinite()) {
          throw InputError(source_, r.line,
                           "camera '" + c.name + "': rotation: a value is not finite");
        }
        if ((R * R.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-4 ||
            R.determinant() < 0) {
          throw InputError(source_, r.line,
                           "camera '" + c.name + "': rotation: the 3x3 matrix is not a rotation");
        }
        SetRotation(R, &c);
      } else {
        c.rotation_rodrigues = Vector3("rotation");
      }
    }
    c.translation_m = Vector3("translation") * options.file_unit_m;
    ValidateCamera(c, source_, line_);
    return c;
  }

 private:
  static std::string Describe(const toml::node& node) {
    if (node.is_string()) return node.as_string()->get();
    if (node.is_boolean()) return node.as_boolean()->get() ? "true" : "false";
    if (node.is_array()) return "[...]";
    if (node.is_table()) return "{...}";
    return "?";
  }

  const toml::table& table_;
  std::string key_;
  const std::string& source_;
  int line_;
  Camera camera_;
};

bool IsCameraTable(const toml::table& table) {
  for (const char* key : kCameraKeys) {
    if (table.contains(key)) return true;
  }
  return false;
}

void CheckUniqueNames(const Rig& rig, const std::string& source) {
  std::set<std::string> seen;
  for (const Camera& c : rig.cameras) {
    if (!seen.insert(c.name).second)
      throw InputError(source, "camera '" + c.name + "' appears twice");
  }
}

// ---------------------------------------------------------------------------------------
// Number formatting: shortest text that reads back as the same double.

std::string FormatDouble(double v) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), v);
  std::string s(buffer, result.ptr);
  if (s.find_first_of(".eEn") == std::string::npos) s += ".0";
  return s;
}

bool IsBareKey(const std::string& key);

// The table key of camera `index`: its name (as Pose2Sim writes it) where that is a plain key
// not taken yet, else cam_<index + 1> (with a suffix if even that is taken). Readers go by
// `name`, so the key only has to be unique.
std::string TableKey(const Rig& rig, size_t index, std::set<std::string>* taken) {
  const std::string& name = rig.cameras[index].name;
  std::string key = name;
  if (!IsBareKey(key) || taken->count(key)) {
    key = "cam_" + std::to_string(index + 1);
    for (int suffix = 2; taken->count(key); ++suffix) {
      key = "cam_" + std::to_string(index + 1) + "_" + std::to_string(suffix);
    }
  }
  taken->insert(key);
  return key;
}

bool IsBareKey(const std::string& key) {
  if (key.empty()) return false;
  for (char ch : key) {
    if (!std::isalnum(static_cast<unsigned char>(ch)) && ch != '_' && ch != '-') return false;
  }
  return true;
}

// A TOML basic string: quotes, backslashes and control characters escaped.
std::string QuoteToml(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    const unsigned char u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (u < 0x20 || u == 0x7F) {
      char escaped[8];
      std::snprintf(escaped, sizeof(escaped), "\\u%04X", u);
      out += escaped;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

// ---------------------------------------------------------------------------------------
// OpenCV FileStorage

class OpenCvFile {
 public:
  explicit OpenCvFile(const std::string& path) : path_(path) {
    try {
      if (!fs_.open(path, cv::FileStorage::READ)) throw InputError(path, "cannot open");
    } catch (const cv::Exception& e) {
      throw InputError(path, "not a readable OpenCV FileStorage file: " + e.msg);
    }
  }
  const std::string& path() const { return path_; }
  cv::FileNode operator[](const std::string& key) const { return fs_[key]; }
  bool Has(const std::string& key) const { return !fs_[key].empty(); }

  [[noreturn]] void Fail(const std::string& camera, const std::string& field,
                         const std::string& problem) const {
    throw InputError(path_, "camera '" + camera + "': " + field + ": " + problem);
  }

  // The !!opencv-matrix at `key` as doubles, row-major, with its shape.
  cv::Mat Read(const std::string& camera, const std::string& key) const {
    const cv::FileNode node = fs_[key];
    if (node.empty()) Fail(camera, key, "missing");
    cv::Mat m;
    try {
      node >> m;
    } catch (const cv::Exception& e) {
      Fail(camera, key, "not a matrix: " + e.msg);
    }
    if (m.empty()) Fail(camera, key, "not an !!opencv-matrix");
    cv::Mat d;
    m.convertTo(d, CV_64F);
    return d;
  }

  static std::vector<double> Values(const cv::Mat& m) {
    const cv::Mat row = m.reshape(1, 1);
    return std::vector<double>(row.begin<double>(), row.end<double>());
  }

  // A matrix of rows x cols (either orientation of a vector accepted when cols == 1).
  std::vector<double> Matrix(const std::string& camera, const std::string& key, int rows,
                             int cols) const {
    const cv::Mat m = Read(camera, key);
    const bool vector_ok =
        cols == 1 && static_cast<int>(m.total()) == rows && (m.rows == 1 || m.cols == 1);
    if (!vector_ok && (m.rows != rows || m.cols != cols)) {
      Fail(camera, key,
           "expected " + std::to_string(rows) + "x" + std::to_string(cols) + ", got " +
               std::to_string(m.rows) + "x" + std::to_string(m.cols));
    }
    return Values(m);
  }

  // A vector of any length and orientation (distortion coefficients).
  std::vector<double> Vector(const std::string& camera, const std::string& key) const {
    const cv::Mat m = Read(camera, key);
    if (m.rows != 1 && m.cols != 1) Fail(camera, key, "expected a 1xN or Nx1 matrix");
    return Values(m);
  }

  double Real(const std::string& camera, const std::string& key) const {
    const cv::FileNode node = fs_[key];
    if (!node.isReal() && !node.isInt()) Fail(camera, key, "expected a number");
    return node.real();
  }

 private:
  std::string path_;
  cv::FileStorage fs_;
};

void SetIntrinsics(const std::vector<double>& K, Camera* c, const OpenCvFile& file,
                   const std::string& key) {
  c->fx = K[0];
  c->cx = K[2];
  c->fy = K[4];
  c->cy = K[5];
  if (std::isfinite(K[1]) && std::abs(K[1]) > 1e-9 * std::abs(c->fx)) {
    file.Fail(c->name, key, "skew is not supported");
  }
}

void SetDistortion(const std::vector<double>& d, Camera* c, const OpenCvFile& file,
                   const std::string& key) {
  std::vector<double> coefficients = d;
  // EasyMocap and OpenCV write 5 coefficients even for 4-parameter models; trailing zeros
  // beyond the model are harmless, anything else is not supported.
  const int max = c->fisheye ? 4 : 5;
  while (static_cast<int>(coefficients.size()) > max && coefficients.back() == 0.0)
    coefficients.pop_back();
  if (coefficients.size() < 4 || static_cast<int>(coefficients.size()) > max) {
    file.Fail(c->name, key,
              "expected " + std::string(c->fisheye ? "4" : "4 or 5") + " coefficients, got " +
                  std::to_string(d.size()));
  }
  c->num_distortion = static_cast<int>(coefficients.size());
  std::fill(c->distortion.begin(), c->distortion.end(), 0.0);
  std::copy(coefficients.begin(), coefficients.end(), c->distortion.begin());
}

std::vector<std::string> ReadNames(const OpenCvFile& file) {
  std::vector<std::string> names;
  const cv::FileNode node = file["names"];
  if (!node.isSeq()) throw InputError(file.path(), "names: expected a list of camera names");
  for (const cv::FileNode& n : node) {
    if (n.isString()) {
      names.push_back(n.string());
    } else if (n.isInt()) {
      names.push_back(std::to_string(static_cast<int>(n)));
    } else {
      throw InputError(file.path(), "names: expected camera names, got a non-string entry");
    }
  }
  if (names.empty()) throw InputError(file.path(), "names: no cameras");
  return names;
}

// The file beside `path` whose name swaps "intri" for "extri" (or the reverse), if any.
std::string Sibling(const std::string& path, const std::string& from, const std::string& to) {
  const fs::path p(path);
  std::string name = p.filename().string();
  const size_t at = name.find(from);
  if (at == std::string::npos) return "";
  name.replace(at, from.size(), to);
  const fs::path sibling = p.parent_path() / name;
  return fs::exists(sibling) ? sibling.string() : "";
}

bool HasExtrinsics(const OpenCvFile& f, const std::string& n) {
  return f.Has("R_" + n) || f.Has("Rot_" + n) || f.Has("T_" + n);
}

Rig ReadEasyMocap(const OpenCvFile& file, const CalibrationOptions& options) {
  const std::vector<std::string> names = ReadNames(file);
  // Intrinsics and extrinsics may sit in two files (intri.yml, extri.yml).
  const OpenCvFile* intri = &file;
  const OpenCvFile* extri = &file;
  std::unique_ptr<OpenCvFile> other;
  if (!file.Has("K_" + names[0])) {
    const std::string path = Sibling(file.path(), "extri", "intri");
    if (path.empty())
      throw InputError(file.path(), "camera '" + names[0] + "': K_" + names[0] +
                                        ": missing (and no intri.yml beside it)");
    other = std::make_unique<OpenCvFile>(path);
    intri = other.get();
  } else if (!HasExtrinsics(file, names[0])) {
    const std::string path = Sibling(file.path(), "intri", "extri");
    if (path.empty())
      throw InputError(file.path(), "camera '" + names[0] + "': R_" + names[0] +
                                        ": missing (and no extri.yml beside it)");
    other = std::make_unique<OpenCvFile>(path);
    extri = other.get();
  }
  Rig rig;
  for (const std::string& n : names) {
    Camera c;
    c.name = n;
    c.fisheye = intri->Has("fisheye_" + n) && intri->Real(n, "fisheye_" + n) != 0.0;
    SetIntrinsics(intri->Matrix(n, "K_" + n, 3, 3), &c, *intri, "K_" + n);
    const std::string dist_key = intri->Has("dist_" + n) ? "dist_" + n : "D_" + n;
    if (intri->Has(dist_key)) {
      SetDistortion(intri->Vector(n, dist_key), &c, *intri, dist_key);
    } else {
      c.num_distortion = c.fisheye ? 4 : 5;
    }
    if (intri->Has("W_" + n) && intri->Has("H_" + n)) {
      c.width = ImageSide(intri->Real(n, "W_" + n));
      c.height = ImageSide(intri->Real(n, "H_" + n));
    } else if (std::isfinite(c.cx) && std::isfinite(c.cy)) {
      c.width = ImageSide(2.0 * c.cx);
      c.height = ImageSide(2.0 * c.cy);
    }
    if (extri->Has("R_" + n)) {
      const std::vector<double> r = extri->Matrix(n, "R_" + n, 3, 1);
      c.rotation_rodrigues = Eigen::Vector3d(r[0], r[1], r[2]);
    } else {
      const std::vector<double> r = extri->Matrix(n, "Rot_" + n, 3, 3);
      Eigen::Matrix3d R;
      for (int i = 0; i < 9; ++i) R(i / 3, i % 3) = r[i];
      if (!R.allFinite()) extri->Fail(n, "Rot_" + n, "a value is not finite");
      SetRotation(R, &c);
    }
    const std::vector<double> t = extri->Matrix(n, "T_" + n, 3, 1);
    c.translation_m = Eigen::Vector3d(t[0], t[1], t[2]) * options.file_unit_m;
    ValidateCamera(c, file.path());
    rig.cameras.push_back(std::move(c));
  }
  return rig;
}

Rig ReadOpenCvSample(const OpenCvFile& file) {
  Camera c;
  c.name = file.Has("camera_name") && file["camera_name"].isString()
               ? file["camera_name"].string()
               : fs::path(file.path()).stem().string();
  c.fisheye = file.Has("fisheye_model") && file.Real(c.name, "fisheye_model") != 0.0;
  if (!file.Has("image_width") || !file.Has("image_height")) {
    file.Fail(c.name, file.Has("image_width") ? "image_height" : "image_width", "missing");
  }
  c.width = ImageSide(file.Real(c.name, "image_width"));
  c.height = ImageSide(file.Real(c.name, "image_height"));
  SetIntrinsics(file.Matrix(c.name, "camera_matrix", 3, 3), &c, file, "camera_matrix");
  SetDistortion(file.Vector(c.name, "distortion_coefficients"), &c, file,
                "distortion_coefficients");
  ValidateCamera(c, file.path());
  Rig rig;
  rig.cameras.push_back(std::move(c));
  return rig;
}

void WriteOpenCv(const std::string& path, const Rig& rig, double file_unit_m) {
  cv::FileStorage fs;
  try {
    if (!fs.open(path, cv::FileStorage::WRITE)) throw InputError(path, "cannot write");
    fs << "names"
       << "[";
    for (const Camera& c : rig.cameras) fs << c.name;
    fs << "]";
    for (const Camera& c : rig.cameras) {
      const std::string& n = c.name;
      fs << "K_" + n << cv::Mat(cv::Matx33d(c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1));
      cv::Mat dist(1, 5, CV_64F, cv::Scalar(0));
      for (int i = 0; i < c.num_distortion; ++i) dist.at<double>(0, i) = c.distortion[i];
      fs << "dist_" + n << dist;
      fs << "H_" + n << c.height << "W_" + n << c.width;
      if (c.fisheye) fs << "fisheye_" + n << 1;
      const Eigen::Matrix3d R = c.Rotation();
      cv::Matx33d rot;
      for (int i = 0; i < 9; ++i) rot(i / 3, i % 3) = R(i / 3, i % 3);
      fs << "R_" + n
         << cv::Mat(cv::Vec3d(c.rotation_rodrigues.x(), c.rotation_rodrigues.y(),
                              c.rotation_rodrigues.z()));
      fs << "Rot_" + n << cv::Mat(rot);
      const Eigen::Vector3d t = c.translation_m / file_unit_m;
      fs << "T_" + n << cv::Mat(cv::Vec3d(t.x(), t.y(), t.z()));
    }
    fs.release();
  } catch (const cv::Exception& e) {
    throw InputError(path, "cannot write: " + e.msg);
  }
}

std::string Lower(std::string s) {
  for (char& ch : s) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return s;
}

}  // namespace

int Rig::Find(std::string_view name) const {
  for (int i = 0; i < size(); ++i) {
    if (cameras[i].name == name) return i;
  }
  return -1;
}

std::vector<std::string> Rig::Names() const {
  std::vector<std::string> names;
  for (const Camera& c : cameras) names.push_back(c.name);
  return names;
}

double LengthUnitFromName(std::string_view name) {
  if (name == "m") return 1.0;
  if (name == "cm") return 0.01;
  if (name == "mm") return 0.001;
  throw InputError("units", "'" + std::string(name) + "' is not one of m, cm, mm");
}

CalibrationFormat CalibrationFormatFromPath(const std::string& path) {
  const std::string ext = Lower(fs::path(path).extension().string());
  if (ext == ".toml") return CalibrationFormat::kToml;
  if (ext == ".yml" || ext == ".yaml" || ext == ".xml" || ext == ".json")
    return CalibrationFormat::kOpenCv;
  throw InputError(path,
                   "unknown calibration format '" + ext +
                       "' (expected .toml for Pose2Sim/anipose, .yml/.yaml/.xml/.json for OpenCV)");
}

Rig ParseTomlCalibration(std::string_view text, const std::string& source,
                         const CalibrationOptions& options) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    throw InputError(source, static_cast<int>(e.source().begin.line),
                     "not valid TOML: " + std::string(e.description()));
  }
  // toml++ keeps tables sorted by key; restore the file's order.
  std::vector<std::pair<int, std::string>> order;
  for (auto&& [key, node] : root) {
    const toml::table* table = node.as_table();
    if (!table || !IsCameraTable(*table)) continue;
    order.emplace_back(LineOf(node), std::string(key.str()));
  }
  std::sort(order.begin(), order.end());
  Rig rig;
  for (const auto& [line, key] : order) {
    CameraTable table(*root[key].as_table(), key, source);
    Camera camera = table.Parse(options);
    if (rig.Find(camera.name) >= 0)
      throw InputError(source, line, "camera '" + camera.name + "' appears twice");
    rig.cameras.push_back(std::move(camera));
  }
  if (rig.cameras.empty())
    throw InputError(source, "no camera tables (a table with name, size, matrix, ...)");
  return rig;
}

Rig ReadOpenCvCalibration(const std::string& path, const CalibrationOptions& options) {
  const OpenCvFile file(path);
  Rig rig;
  if (file.Has("names")) {
    rig = ReadEasyMocap(file, options);
  } else if (file.Has("camera_matrix")) {
    rig = ReadOpenCvSample(file);
  } else {
    throw InputError(path,
                     "not a known OpenCV calibration layout: expected 'names' with K_<name>, "
                     "dist_<name>, R_<name>, T_<name> (EasyMocap) or 'camera_matrix' and "
                     "'distortion_coefficients' (OpenCV's calibration sample)");
  }
  CheckUniqueNames(rig, path);
  return rig;
}

Rig ReadCalibration(const std::string& path, const CalibrationOptions& options) {
  switch (CalibrationFormatFromPath(path)) {
    case CalibrationFormat::kToml:
      return ParseTomlCalibration(ReadFileText(path), path, options);
    case CalibrationFormat::kOpenCv:
      if (!fs::exists(path)) throw InputError(path, "cannot open: no such file");
      return ReadOpenCvCalibration(path, options);
  }
  throw CheckError("unreachable");
}

std::string FormatPose2SimToml(const Rig& rig, double file_unit_m) {
  std::ostringstream out;
  std::set<std::string> keys = {"metadata"};
  for (const Camera& c : rig.cameras) {
    out << "[" << TableKey(rig, &c - rig.cameras.data(), &keys) << "]\n";
    out << "name = " << QuoteToml(c.name) << "\n";
    out << "size = [ " << FormatDouble(c.width) << ", " << FormatDouble(c.height) << "]\n";
    out << "matrix = [ [ " << FormatDouble(c.fx) << ", 0.0, " << FormatDouble(c.cx) << "], [ 0.0, "
        << FormatDouble(c.fy) << ", " << FormatDouble(c.cy) << "], [ 0.0, 0.0, 1.0]]\n";
    out << "distortions = [";
    for (int i = 0; i < c.num_distortion; ++i)
      out << (i ? ", " : " ") << FormatDouble(c.distortion[i]);
    out << "]\n";
    out << "rotation = [ " << FormatDouble(c.rotation_rodrigues.x()) << ", "
        << FormatDouble(c.rotation_rodrigues.y()) << ", " << FormatDouble(c.rotation_rodrigues.z())
        << "]\n";
    const Eigen::Vector3d t = c.translation_m / file_unit_m;
    out << "translation = [ " << FormatDouble(t.x()) << ", " << FormatDouble(t.y()) << ", "
        << FormatDouble(t.z()) << "]\n";
    out << "fisheye = " << (c.fisheye ? "true" : "false") << "\n\n";
  }
  out << "[metadata]\nadjusted = false\nerror = 0.0\n";
  return out.str();
}

void WriteCalibration(const std::string& path, const Rig& rig, const CalibrationOptions& options) {
  switch (CalibrationFormatFromPath(path)) {
    case CalibrationFormat::kToml: {
      std::ofstream out(path, std::ios::binary);
      if (!out) throw InputError(path, "cannot write");
      out << FormatPose2SimToml(rig, options.file_unit_m);
      if (!out.flush()) throw InputError(path, "cannot write");
      return;
    }
    case CalibrationFormat::kOpenCv:
      WriteOpenCv(path, rig, options.file_unit_m);
      return;
  }
}

}  // namespace mocap
