#include "service/output/notifier.h"

#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>

namespace mocap {

Notifier::Notifier() : fd_(eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC)) {
  if (fd_ < 0) throw std::runtime_error(std::string("eventfd: ") + std::strerror(errno));
}

Notifier::~Notifier() { close(fd_); }

void Notifier::Notify() {
  const uint64_t one = 1;
  // A full counter (2^64 - 2 pending wake-ups) cannot happen; EAGAIN would only mean "already set".
  [[maybe_unused]] ssize_t n = write(fd_, &one, sizeof(one));
}

void Notifier::Drain() {
  uint64_t value;
  [[maybe_unused]] ssize_t n = read(fd_, &value, sizeof(value));
}

}  // namespace mocap
