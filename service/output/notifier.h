// A wake-up signal another thread can poll on: an eventfd, readable once Notify() was called
// until Drain(). Lets a thread that waits in zmq::poll on its sockets also wake for a queue.
#pragma once

namespace mocap {

class Notifier {
 public:
  Notifier();
  ~Notifier();
  Notifier(const Notifier&) = delete;
  Notifier& operator=(const Notifier&) = delete;

  void Notify();
  void Drain();
  int fd() const { return fd_; }

 private:
  int fd_ = -1;
};

}  // namespace mocap
