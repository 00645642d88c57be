#include "service/config_reader.h"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "ik/input_error.h"
#include "service/data_paths.h"

namespace mocap {
namespace {

std::string Describe(const YAML::Node& node) {
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  if (node.IsMap()) return "a mapping";
  return "nothing";
}

}  // namespace

InputError WithFieldName(const InputError& e, const std::string& field) {
  // what() is "source:line: message" or "source: message".
  std::string message = e.what();
  const std::string prefix =
      e.line() > 0 ? e.source() + ":" + std::to_string(e.line()) + ": " : e.source() + ": ";
  if (message.compare(0, prefix.size(), prefix) == 0) message = message.substr(prefix.size());
  return InputError(e.source(), e.line(), "field '" + field + "': " + message);
}

std::string ExpandVariables(const std::string& text) {
  std::string out;
  size_t i = 0;
  while (i < text.size()) {
    if (text.compare(i, 2, "${") == 0) {
      const size_t end = text.find('}', i + 2);
      if (end == std::string::npos)
        throw std::invalid_argument("unterminated ${ in '" + text + "'");
      const std::string name = text.substr(i + 2, end - i - 2);
      if (name == "MOCAP_DATA") {
        out += BundledDataDir();
      } else if (name == "MOCAP_MODELS") {
        out += BundledModelsDir();
      } else if (const char* value = std::getenv(name.c_str())) {
        out += value;
      } else {
        throw std::invalid_argument("unknown variable ${" + name + "}");
      }
      i = end + 1;
    } else {
      out.push_back(text[i++]);
    }
  }
  return out;
}

ConfigNode::ConfigNode(YAML::Node node, std::string source, std::string path, std::string dir)
    : node_(std::move(node)),
      source_(std::move(source)),
      path_(std::move(path)),
      dir_(std::move(dir)) {
  if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
    throw InputError(source_, node_.Mark().line + 1,
                     "field '" + (path_.empty() ? std::string("(top level)") : path_) +
                         "': expected a mapping, got " + Describe(node_));
  }
}

std::string ConfigNode::FieldName(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

int ConfigNode::LineOf(const std::string& key) const {
  if (!node_.IsMap()) return node_.IsDefined() ? node_.Mark().line + 1 : 0;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    if (it->first.IsScalar() && it->first.Scalar() == key) return it->first.Mark().line + 1;
  }
  return node_.Mark().line + 1;
}

void ConfigNode::Fail(const std::string& key, const std::string& message) const {
  throw InputError(source_, LineOf(key), "field '" + FieldName(key) + "': " + message);
}

bool ConfigNode::Has(const std::string& key) const {
  return node_.IsMap() && node_[key].IsDefined() && !node_[key].IsNull();
}

YAML::Node ConfigNode::Value(const std::string& key) {
  known_.insert(key);
  if (!node_.IsMap()) return YAML::Node();
  return node_[key];
}

bool ConfigNode::GetString(const std::string& key, std::string* value) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  if (!v.IsScalar()) Fail(key, "expected a string, got " + Describe(v));
  *value = v.Scalar();
  return true;
}

bool ConfigNode::GetBool(const std::string& key, bool* value) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  bool b;
  if (!v.IsScalar() || !YAML::convert<bool>::decode(v, b))
    Fail(key, "expected true or false, got " + Describe(v));
  *value = b;
  return true;
}

bool ConfigNode::GetInt(const std::string& key, int64_t* value, int64_t min, int64_t max) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  long long i;
  if (!v.IsScalar() || !YAML::convert<long long>::decode(v, i))
    Fail(key, "expected an integer, got " + Describe(v));
  if (i < min || i > max)
    Fail(key, "must be in [" + std::to_string(min) + ", " + std::to_string(max) + "], got " +
                  std::to_string(i));
  *value = i;
  return true;
}

bool ConfigNode::GetInt(const std::string& key, int* value, int min, int max) {
  int64_t v;
  if (!GetInt(key, &v, min, max)) return false;
  *value = static_cast<int>(v);
  return true;
}

bool ConfigNode::GetUint64(const std::string& key, uint64_t* value) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  unsigned long long u;
  if (!v.IsScalar() || (!v.Scalar().empty() && v.Scalar()[0] == '-') ||
      !YAML::convert<unsigned long long>::decode(v, u))
    Fail(key, "expected a non-negative integer, got " + Describe(v));
  *value = u;
  return true;
}

bool ConfigNode::GetDouble(const std::string& key, double* value, double min, double max) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  double d;
  if (!v.IsScalar() || !YAML::convert<double>::decode(v, d) || !std::isfinite(d))
    Fail(key, "expected a number, got " + Describe(v));
  if (d < min || d > max) {
    auto fmt = [](double x) {
      if (x == std::numeric_limits<double>::max()) return std::string("inf");
      std::string s = std::to_string(x);
      s.erase(s.find_last_not_of('0') + 1);
      if (s.back() == '.') s.pop_back();
      return s;
    };
    Fail(key, "must be in [" + fmt(min) + ", " + fmt(max) + "], got " + v.Scalar());
  }
  *value = d;
  return true;
}

bool ConfigNode::GetChoice(const std::string& key, std::string* value,
                           const std::vector<std::string>& choices) {
  std::string s;
  if (!GetString(key, &s)) return false;
  for (const std::string& c : choices) {
    if (c == s) {
      *value = s;
      return true;
    }
  }
  std::string list;
  for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
  Fail(key, "'" + s + "' is not one of: " + list);
}

bool ConfigNode::GetPath(const std::string& key, std::string* value, bool must_exist) {
  std::string s;
  if (!GetString(key, &s)) return false;
  try {
    s = ExpandVariables(s);
  } catch (const std::invalid_argument& e) {
    Fail(key, e.what());
  }
  std::filesystem::path p(s);
  if (p.is_relative() && !dir_.empty()) p = std::filesystem::path(dir_) / p;
  p = p.lexically_normal();
  if (must_exist) {
    std::error_code ec;  // a name too long or a folder that cannot be read: refused, named
    if (!std::filesystem::exists(p, ec))
      Fail(key, (ec && ec != std::errc::no_such_file_or_directory
                     ? "cannot read " + p.string() + ": " + ec.message()
                     : "no such file: " + p.string()));
  }
  *value = p.string();
  return true;
}

bool ConfigNode::GetStringList(const std::string& key, std::vector<std::string>* values) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  values->clear();
  if (v.IsScalar()) {
    values->push_back(v.Scalar());
    return true;
  }
  if (!v.IsSequence()) Fail(key, "expected a list of strings, got " + Describe(v));
  for (const YAML::Node& item : v) {
    if (!item.IsScalar()) Fail(key, "expected a list of strings, got an element " + Describe(item));
    values->push_back(item.Scalar());
  }
  return true;
}

bool ConfigNode::GetStringMap(const std::string& key,
                              std::vector<std::pair<std::string, std::string>>* values) {
  YAML::Node v = Value(key);
  if (!v.IsDefined() || v.IsNull()) return false;
  if (!v.IsMap()) Fail(key, "expected a mapping of names to strings, got " + Describe(v));
  values->clear();
  for (auto it = v.begin(); it != v.end(); ++it) {
    if (!it->second.IsScalar())
      throw InputError(
          source_, it->second.Mark().line + 1,
          "field '" + FieldName(key) + "." + it->first.Scalar() + "': expected a string");
    values->emplace_back(it->first.Scalar(), it->second.Scalar());
  }
  return true;
}

ConfigNode ConfigNode::Child(const std::string& key) {
  YAML::Node v = Value(key);
  if (v.IsDefined() && !v.IsNull() && !v.IsMap())
    Fail(key, "expected a mapping, got " + Describe(v));
  return ConfigNode(v.IsDefined() ? v : YAML::Node(), source_, FieldName(key), dir_);
}

std::vector<ConfigNode> ConfigNode::ChildList(const std::string& key) {
  YAML::Node v = Value(key);
  std::vector<ConfigNode> out;
  if (!v.IsDefined() || v.IsNull()) return out;
  if (!v.IsSequence()) Fail(key, "expected a list, got " + Describe(v));
  for (size_t i = 0; i < v.size(); ++i)
    out.emplace_back(v[i], source_, FieldName(key) + "[" + std::to_string(i) + "]", dir_);
  return out;
}

void ConfigNode::CheckKnown() const {
  if (!node_.IsMap()) return;
  for (auto it = node_.begin(); it != node_.end(); ++it) {
    const std::string key = it->first.IsScalar() ? it->first.Scalar() : "?";
    if (!known_.count(key)) {
      std::string list;
      for (const std::string& k : known_) list += (list.empty() ? "" : ", ") + k;
      throw InputError(source_, it->first.Mark().line + 1,
                       "field '" + FieldName(key) + "': unknown key (known here: " + list + ")");
    }
  }
}

}  // namespace mocap
