// What every fuzz target counts as a finding, besides signals and sanitizer reports (which
// libFuzzer catches by itself): any exception but the product's own InputError. A CheckError,
// std::bad_alloc, std::out_of_range, a yaml-cpp or protobuf exception that escapes a reader is
// a bug; it is printed and turned into an abort, the crash libFuzzer keeps the input of.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <exception>

#include "ik/input_error.h"

namespace mocap::fuzz {

[[noreturn]] inline void Finding(const char* what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what);
  std::fflush(stderr);
  std::abort();
}

// Runs `f`: true when it returned, false when it threw an InputError; any other exception is a
// finding.
template <typename F>
bool AcceptedOrInputError(F&& f) {
  try {
    f();
    return true;
  } catch (const InputError&) {
    return false;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz finding: exception other than InputError: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "fuzz finding: an exception of no std type\n");
  }
  std::fflush(stderr);
  std::abort();
}

// Runs `f`, where anything thrown at all is a finding (reading back what was just accepted).
template <typename F>
void MustNotThrow(F&& f) {
  try {
    f();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz finding: exception where none may be: %s\n", e.what());
    std::fflush(stderr);
    std::abort();
  } catch (...) {
    Finding("an exception of no std type where none may be");
  }
}

}  // namespace mocap::fuzz
