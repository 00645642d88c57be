// Reading a YAML config with every error naming its file, line and field. A ConfigNode is a
// mapping at some field path ("publish.curve"); each Get* marks its key as known, and
// CheckKnown() then refuses any key nobody asked for.
#pragma once

#include <yaml-cpp/yaml.h>

#include "ik/input_error.h"

#include <cstdint>
#include <functional>
#include <set>
#include <string>
#include <vector>

namespace mocap {

class ConfigNode {
 public:
  // `node` must be a map (or null: an absent section reads as empty). `dir` is where relative
  // paths are resolved.
  ConfigNode(YAML::Node node, std::string source, std::string path, std::string dir);

  bool Has(const std::string& key) const;
  // Each returns true and sets *value when the key is present; throws InputError naming the
  // field when it is present with the wrong type or out of range.
  bool GetString(const std::string& key, std::string* value);
  bool GetBool(const std::string& key, bool* value);
  bool GetInt(const std::string& key, int64_t* value, int64_t min, int64_t max);
  bool GetInt(const std::string& key, int* value, int min, int max);
  bool GetUint64(const std::string& key, uint64_t* value);
  bool GetDouble(const std::string& key, double* value, double min, double max);
  // One of `choices`.
  bool GetChoice(const std::string& key, std::string* value,
                 const std::vector<std::string>& choices);
  // A path, resolved against the config's folder; ${VAR} expands environment variables and
  // the built-ins ${MOCAP_DATA} and ${MOCAP_MODELS}. With must_exist the file (or folder) must
  // exist.
  bool GetPath(const std::string& key, std::string* value, bool must_exist);
  bool GetStringList(const std::string& key, std::vector<std::string>* values);
  // A sub-mapping (absent: an empty node).
  ConfigNode Child(const std::string& key);
  // A sequence of mappings.
  std::vector<ConfigNode> ChildList(const std::string& key);
  // A mapping of name -> scalar string.
  bool GetStringMap(const std::string& key,
                    std::vector<std::pair<std::string, std::string>>* values);

  // Throws for the first key that no Get*/Child call asked for.
  void CheckKnown() const;

  // An InputError for `key` of this node: "file:line: field 'a.b.key': message".
  [[noreturn]] void Fail(const std::string& key, const std::string& message) const;
  std::string FieldName(const std::string& key) const;
  const std::string& dir() const { return dir_; }
  const std::string& source() const { return source_; }

 private:
  YAML::Node Value(const std::string& key);
  int LineOf(const std::string& key) const;

  YAML::Node node_;
  std::string source_, path_, dir_;
  std::set<std::string> known_;
};

// `e` again with "field 'FIELD': " in front of its message (its file and line kept).
InputError WithFieldName(const InputError& e, const std::string& field);

// Runs `f`; an InputError it throws (a file the field names) gets the field in front.
template <typename F>
auto WithField(const std::string& field, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const InputError& e) {
    throw WithFieldName(e, field);
  }
}

// Expands ${VAR}: built-ins MOCAP_DATA / MOCAP_MODELS, then the environment. Unknown
// variables throw std::invalid_argument naming them.
std::string ExpandVariables(const std::string& text);

}  // namespace mocap
