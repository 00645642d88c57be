// A small, portable random number generator: the same seed gives the same numbers on every
// platform and standard library (std::normal_distribution does not promise that), so noise,
// sampling and training are reproducible bit for bit.
#pragma once

#include <cmath>
#include <cstdint>

namespace mocap {

// xoshiro256** seeded through splitmix64; Normal() by Box-Muller.
class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { Seed(seed); }

  // Seeds from one or more values (e.g. a run seed, an epoch and a sample index), so
  // streams that must not depend on thread scheduling get their own generator.
  void Seed(uint64_t seed, uint64_t stream = 0, uint64_t substream = 0) {
    uint64_t x =
        seed ^ (0x9E3779B97F4A7C15ull * (stream + 1)) ^ (0xD1B54A32D192ED03ull * (substream + 1));
    for (uint64_t& s : state_) s = SplitMix(&x);
    has_spare_ = false;
  }

  uint64_t Next() {
    const uint64_t result = Rotl(state_[1] * 5, 7) * 9;
    const uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = Rotl(state_[3], 45);
    return result;
  }

  // Uniform in [0, 1).
  double Uniform() { return (Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Uniform integer in [0, n), n > 0.
  int UniformInt(int n) { return static_cast<int>(Uniform() * n); }
  // Standard normal.
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = Uniform();
    while (u1 <= 0.0) u1 = Uniform();
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kPi * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * kPi * u2);
  }
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }

 private:
  static constexpr double kPi = 3.14159265358979323846;
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static uint64_t SplitMix(uint64_t* x) {
    uint64_t z = (*x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }

  uint64_t state_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace mocap
