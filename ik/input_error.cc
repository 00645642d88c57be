#include "ik/input_error.h"

namespace mocap {
namespace {
std::string Format(const std::string& source, int line, const std::string& message) {
  if (line > 0) return source + ":" + std::to_string(line) + ": " + message;
  return source + ": " + message;
}
}  // namespace

InputError::InputError(std::string source, int line, const std::string& message)
    : std::runtime_error(Format(source, line, message)), source_(std::move(source)), line_(line) {}

}  // namespace mocap
