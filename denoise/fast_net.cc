#include "denoise/fast_net.h"

#include <cmath>

#include <algorithm>
#include <cstring>

#include "ik/input_error.h"

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define MOCAP_HAVE_X86 1
#endif

namespace mocap {
namespace {

constexpr int kLanes = 16;  // output channels per kernel block; channel counts are padded to it

int Pad(int n) { return (n + kLanes - 1) / kLanes * kLanes; }

// C[r * cs + m] = (accumulate ? C[r * cs + m] : 0) + bias[m] + sum_k A[r * as + k] * B[k * M + m]
// for r < rows, m < M (a multiple of kLanes).
void GemmPortable(int rows, int K, int M, const float* A, int as, const float* B, const float* bias,
                  float* C, int cs, bool accumulate) {
  for (int m0 = 0; m0 < M; m0 += kLanes) {
    for (int r = 0; r < rows; ++r) {
      float acc[kLanes];
      float* c = C + static_cast<size_t>(r) * cs + m0;
      for (int i = 0; i < kLanes; ++i) acc[i] = (accumulate ? c[i] : 0.0f) + bias[m0 + i];
      const float* a = A + static_cast<size_t>(r) * as;
      for (int k = 0; k < K; ++k) {
        const float x = a[k];
        const float* b = B + static_cast<size_t>(k) * M + m0;
        for (int i = 0; i < kLanes; ++i) acc[i] += x * b[i];
      }
      for (int i = 0; i < kLanes; ++i) c[i] = acc[i];
    }
  }
}

#ifdef MOCAP_HAVE_X86
__attribute__((target("avx2,fma"))) void GemmAvx2(int rows, int K, int M, const float* A, int as,
                                                  const float* B, const float* bias, float* C,
                                                  int cs, bool accumulate) {
  for (int m0 = 0; m0 < M; m0 += kLanes) {
    const __m256 bias0 = _mm256_loadu_ps(bias + m0), bias1 = _mm256_loadu_ps(bias + m0 + 8);
    int r = 0;
    for (; r + 4 <= rows; r += 4) {
      __m256 c[4][2];
      for (int i = 0; i < 4; ++i) {
        float* ci = C + static_cast<size_t>(r + i) * cs + m0;
        c[i][0] = accumulate ? _mm256_add_ps(_mm256_loadu_ps(ci), bias0) : bias0;
        c[i][1] = accumulate ? _mm256_add_ps(_mm256_loadu_ps(ci + 8), bias1) : bias1;
      }
      const float* a0 = A + static_cast<size_t>(r) * as;
      const float* a1 = a0 + as;
      const float* a2 = a1 + as;
      const float* a3 = a2 + as;
      const float* b = B + m0;
      for (int k = 0; k < K; ++k, b += M) {
        const __m256 b0 = _mm256_loadu_ps(b), b1 = _mm256_loadu_ps(b + 8);
        __m256 x = _mm256_broadcast_ss(a0 + k);
        c[0][0] = _mm256_fmadd_ps(x, b0, c[0][0]);
        c[0][1] = _mm256_fmadd_ps(x, b1, c[0][1]);
        x = _mm256_broadcast_ss(a1 + k);
        c[1][0] = _mm256_fmadd_ps(x, b0, c[1][0]);
        c[1][1] = _mm256_fmadd_ps(x, b1, c[1][1]);
        x = _mm256_broadcast_ss(a2 + k);
        c[2][0] = _mm256_fmadd_ps(x, b0, c[2][0]);
        c[2][1] = _mm256_fmadd_ps(x, b1, c[2][1]);
        x = _mm256_broadcast_ss(a3 + k);
        c[3][0] = _mm256_fmadd_ps(x, b0, c[3][0]);
        c[3][1] = _mm256_fmadd_ps(x, b1, c[3][1]);
      }
      for (int i = 0; i < 4; ++i) {
        float* ci = C + static_cast<size_t>(r + i) * cs + m0;
        _mm256_storeu_ps(ci, c[i][0]);
        _mm256_storeu_ps(ci + 8, c[i][1]);
      }
    }
    for (; r < rows; ++r) {
      float* ci = C + static_cast<size_t>(r) * cs + m0;
      __m256 c0 = accumulate ? _mm256_add_ps(_mm256_loadu_ps(ci), bias0) : bias0;
      __m256 c1 = accumulate ? _mm256_add_ps(_mm256_loadu_ps(ci + 8), bias1) : bias1;
      const float* a = A + static_cast<size_t>(r) * as;
      const float* b = B + m0;
      for (int k = 0; k < K; ++k, b += M) {
        const __m256 x = _mm256_broadcast_ss(a + k);
        c0 = _mm256_fmadd_ps(x, _mm256_loadu_ps(b), c0);
        c1 = _mm256_fmadd_ps(x, _mm256_loadu_ps(b + 8), c1);
      }
      _mm256_storeu_ps(ci, c0);
      _mm256_storeu_ps(ci + 8, c1);
    }
  }
}

bool CpuHasAvx2() {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}
#endif

bool UseAvx2() {
#ifdef MOCAP_HAVE_X86
  static const bool avx2 = CpuHasAvx2();
  return avx2;
#else
  return false;
#endif
}

void Gemm(int rows, int K, int M, const float* A, int as, const float* B, const float* bias,
          float* C, int cs, bool accumulate) {
#ifdef MOCAP_HAVE_X86
  if (UseAvx2()) {
    GemmAvx2(rows, K, M, A, as, B, bias, C, cs, accumulate);
    return;
  }
#endif
  GemmPortable(rows, K, M, A, as, B, bias, C, cs, accumulate);
}

// A channels-last activation with a zero row above and below: row(t), t in [-1, rows].
struct Act {
  int rows = 0, channels = 0;
  std::vector<float> data;
  void Resize(int r, int c) {
    rows = r;
    channels = c;
    data.assign(static_cast<size_t>(r + 2) * c, 0.0f);
  }
  float* row(int t) { return data.data() + static_cast<size_t>(t + 1) * channels; }
};

void Relu(Act& from, Act& to) {
  const size_t n = static_cast<size_t>(from.rows) * from.channels;
  const float* src = from.row(0);
  float* dst = to.row(0);
  for (size_t i = 0; i < n; ++i) dst[i] = std::max(0.0f, src[i]);
}

}  // namespace

bool FastNet::UsesAvx2() { return UseAvx2(); }

FastNet::Conv FastNet::Prepare(const ConvSpec& s) {
  Conv c;
  c.in_padded = Pad(s.in);
  c.out_padded = Pad(s.out);
  c.kernel = s.kernel;
  c.stride = s.stride;
  c.transpose = s.transpose;
  MOCAP_CHECK(static_cast<int>(s.weight.size()) == s.in * s.out * s.kernel);
  MOCAP_CHECK(static_cast<int>(s.bias.size()) == s.out);
  c.b.assign(static_cast<size_t>(s.kernel) * c.in_padded * c.out_padded, 0.0f);
  for (int o = 0; o < s.out; ++o) {
    for (int i = 0; i < s.in; ++i) {
      for (int k = 0; k < s.kernel; ++k) {
        // Conv1d: w[o][i][k] -> row k * in_padded + i; transpose: w[i][o][k] -> tap k, row i.
        const float w = s.transpose ? s.weight[(static_cast<size_t>(i) * s.out + o) * s.kernel + k]
                                    : s.weight[(static_cast<size_t>(o) * s.in + i) * s.kernel + k];
        c.b[(static_cast<size_t>(k) * c.in_padded + i) * c.out_padded + o] = w;
      }
    }
  }
  c.bias.assign(c.out_padded, 0.0f);
  std::copy(s.bias.begin(), s.bias.end(), c.bias.begin());
  return c;
}

FastNet::FastNet(const Unet1dSpec& spec)
    : features_(spec.features),
      inputs_padded_(Pad((spec.relative && spec.pose_context ? 2 : 1) * spec.features)),
      outputs_padded_(Pad(spec.features)),
      window_(spec.window),
      relative_(spec.relative),
      widths_(spec.widths),
      blocks_(spec.blocks) {
  const int levels = static_cast<int>(widths_.size());
  MOCAP_CHECK(levels >= 1 && static_cast<int>(blocks_.size()) == levels);
  lengths_.assign(levels, window_);
  for (int l = 1; l < levels; ++l) lengths_[l] = (lengths_[l - 1] + 1) / 2;
  stem_ = Prepare(spec.stem);
  head_ = Prepare(spec.head);
  for (const auto& level : spec.encoder) {
    encoder_.emplace_back();
    for (const ConvSpec& c : level) encoder_.back().push_back(Prepare(c));
  }
  for (const auto& level : spec.decoder) {
    decoder_.emplace_back();
    for (const ConvSpec& c : level) decoder_.back().push_back(Prepare(c));
  }
  for (const ConvSpec& c : spec.down) down_.push_back(Prepare(c));
  for (const ConvSpec& c : spec.up) up_.push_back(Prepare(c));
  mean_ = spec.mean;
  std_ = spec.stddev;
  for (float s : std_) inv_std_.push_back(1.0f / s);
  relative_std_ = spec.relative_std;
  for (float s : relative_std_) inv_relative_std_.push_back(1.0f / s);
  MOCAP_CHECK(!relative_ || static_cast<int>(relative_std_.size()) == features_);
  max_correction_ = spec.max_correction;
  context_ = spec.pose_context;
  base_ = spec.base;
  MOCAP_CHECK(base_.empty() || static_cast<int>(base_.size()) == window_ * window_);
  // Every dimension the scratch buffers of Run() depend on.
  shape_ = {window_, inputs_padded_, outputs_padded_, levels};
  for (int l = 0; l < levels; ++l) {
    shape_.push_back(lengths_[l]);
    shape_.push_back(Pad(widths_[l]));
  }
}

void FastNet::Run(const float* in, int batch, float* out) const {
  const int levels = static_cast<int>(widths_.size());
  const int T = window_, F = features_, Fp = inputs_padded_;
  // Per-thread scratch, shared by every FastNet run on the thread: resized whenever this
  // network's shape differs from the last one's in any dimension (a scratch sized for another
  // network's widths would be read and written with the wrong row strides, or overrun).
  struct Scratch {
    std::vector<int> shape;  // FastNet::shape_ of the network the buffers are sized for
    Act x, y, up;
    std::vector<Act> h, r, u;
  };
  thread_local Scratch s;
  if (s.shape != shape_) {
    s.shape = shape_;
    s.x.Resize(T, Fp);
    s.y.Resize(T, outputs_padded_);
    s.up.Resize(2 * lengths_[0], Pad(*std::max_element(widths_.begin(), widths_.end())));
    s.h.assign(levels, Act());
    s.r.assign(levels, Act());
    s.u.assign(levels, Act());
    for (int l = 0; l < levels; ++l) {
      s.h[l].Resize(lengths_[l], Pad(widths_[l]));
      s.r[l].Resize(lengths_[l], Pad(widths_[l]));
      s.u[l].Resize(lengths_[l], Pad(widths_[l]));
    }
  }
  // conv(k = 3 or 1) of `from` into `to`, rows = to.rows.
  auto conv = [](const Conv& c, Act& from, Act& to, bool accumulate) {
    const int K = c.kernel * c.in_padded;
    const float* A = c.kernel == 3 ? from.row(-1) : from.row(0);
    Gemm(to.rows, K, c.out_padded, A, c.stride * c.in_padded, c.b.data(), c.bias.data(), to.row(0),
         to.channels, accumulate);
  };
  auto blocks = [&](const std::vector<Conv>& convs, int l) {
    for (size_t b = 0; b + 1 < convs.size(); b += 2) {
      Relu(s.h[l], s.r[l]);
      conv(convs[b], s.r[l], s.u[l], false);
      Relu(s.u[l], s.r[l]);
      conv(convs[b + 1], s.r[l], s.h[l], true);
    }
  };
  for (int item = 0; item < batch; ++item) {
    const float* x_in = in + static_cast<size_t>(item) * T * F;
    float ref[512];  // window mean per feature (relative input)
    MOCAP_CHECK(F <= 512);
    if (relative_) {
      for (int f = 0; f < F; ++f) {
        float sum = 0.0f;
        for (int t = 0; t < T; ++t) sum += x_in[t * F + f];
        ref[f] = sum / T;
      }
    }
    for (int t = 0; t < T; ++t) {
      float* row = s.x.row(t);
      if (relative_) {
        for (int f = 0; f < F; ++f) {
          row[f] = (x_in[t * F + f] - ref[f]) * inv_relative_std_[f];
          if (context_) row[F + f] = (ref[f] - mean_[f]) * inv_std_[f];
        }
      } else {
        for (int f = 0; f < F; ++f) row[f] = (x_in[t * F + f] - mean_[f]) * inv_std_[f];
      }
    }
    conv(stem_, s.x, s.h[0], false);
    for (int l = 0; l < levels; ++l) {
      blocks(encoder_[l], l);
      if (l + 1 < levels) {
        Relu(s.h[l], s.r[l]);
        conv(down_[l], s.r[l], s.h[l + 1], false);
      }
    }
    for (int l = levels - 2; l >= 0; --l) {
      // Transposed convolution (kernel 2, stride 2): output row 2t + j from input row t, tap j;
      // added onto the encoder's activation of this level (the skip connection).
      Relu(s.h[l + 1], s.r[l + 1]);
      const Conv& c = up_[l];
      for (int j = 0; j < 2; ++j) {
        Gemm(s.h[l + 1].rows, c.in_padded, c.out_padded, s.r[l + 1].row(0), c.in_padded,
             c.b.data() + static_cast<size_t>(j) * c.in_padded * c.out_padded, c.bias.data(),
             s.up.data.data() + static_cast<size_t>(j) * c.out_padded, 2 * c.out_padded, false);
      }
      float* h = s.h[l].row(0);
      const size_t n = static_cast<size_t>(s.h[l].rows) * c.out_padded;
      for (size_t i = 0; i < n; ++i) h[i] += s.up.data[i];
      blocks(decoder_[l], l);
    }
    Relu(s.h[0], s.r[0]);
    conv(head_, s.r[0], s.y, false);
    float* y_out = out + static_cast<size_t>(item) * T * F;
    const float c = max_correction_;
    const std::vector<float>& scale = relative_ ? relative_std_ : std_;
    for (int t = 0; t < T; ++t) {
      const float* y = s.y.row(t);
      for (int f = 0; f < F; ++f) {
        const float n = y[f] * scale[f];
        float base = x_in[t * F + f];
        if (!base_.empty()) {
          base = 0.0f;
          for (int u = 0; u < T; ++u) base += base_[static_cast<size_t>(t) * T + u] * x_in[u * F + f];
        }
        y_out[t * F + f] = base + (c > 0.0f ? c * std::tanh(n / c) : n);
      }
    }
  }
}

}  // namespace mocap
