// Errors in user-supplied input (files, configs, messages), named by source and line.
#pragma once

#include <stdexcept>
#include <string>

namespace mocap {

// Thrown by file and config readers. what() reads "file:line: message" (or "file: message"
// when the line is unknown), ready to print.
class InputError : public std::runtime_error {
 public:
  InputError(std::string source, int line, const std::string& message);
  InputError(std::string source, const std::string& message) : InputError(std::move(source), 0, message) {}

  const std::string& source() const { return source_; }
  int line() const { return line_; }  // 1-based; 0 when unknown.

 private:
  std::string source_;
  int line_;
};

// A broken invariant inside the program (not the user's fault).
class CheckError : public std::logic_error {
 public:
  using std::logic_error::logic_error;
};

}  // namespace mocap

#define MOCAP_CHECK(cond)                                                                  \
  do {                                                                                     \
    if (!(cond))                                                                           \
      throw ::mocap::CheckError(std::string(__FILE__) + ":" + std::to_string(__LINE__) + \
                                ": check failed: " #cond);                                 \
  } while (0)
