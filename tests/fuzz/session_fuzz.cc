// libFuzzer target: session files. The reader must stop at a record cut short or throw an
// InputError for anything corrupt, never crash or loop.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>

#include "capture/session.h"
#include "session.pb.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string path = "/tmp/mocap_session_fuzz_" + std::to_string(getpid()) + ".mocap";
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return 0;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  mocap::fuzz::AcceptedOrInputError([&] {
    mocap::SessionReader reader(path);
    mocap::pb::SessionRecord record;
    uint64_t n = 0;
    while (reader.Next(&record)) {
      if (++n > size) __builtin_trap();  // every record takes at least one byte
    }
  });
  std::remove(path.c_str());  // a run leaves nothing behind
  return 0;
}
