// A libtorch-free inference engine for the unet1d network, for the per-frame hot path.
//
// libtorch's convolutions on one window (T = 16 frames) run far below the machine's speed
// (per-call overhead, small-shape kernels: ~14 GFLOP/s measured here), so streaming runs the
// same arithmetic through a small GEMM kernel instead: activations are channels-last with a
// zero row above and below, so a kernel-3 convolution is a plain matrix product whose input
// rows are overlapping 3-row slices of the buffer (no im2col copy). The kernel uses AVX2+FMA
// when the CPU has them (checked at run time), portable C++ otherwise. Results match
// libtorch to float rounding and do not depend on how many windows are batched.
#pragma once

#include <vector>

namespace mocap {

// One convolution in libtorch's layout: Conv1d weight (out, in, kernel); ConvTranspose1d
// weight (in, out, kernel) with stride == kernel.
struct ConvSpec {
  int in = 0, out = 0, kernel = 1, stride = 1;
  bool transpose = false;
  std::vector<float> weight, bias;
};

// The unet1d network (see model.cc) as plain arrays.
struct Unet1dSpec {
  int features = 0, window = 0;
  std::vector<int> widths, blocks;
  ConvSpec stem, head;
  std::vector<std::vector<ConvSpec>> encoder, decoder;  // per level: 2 convs per residual block
  std::vector<ConvSpec> down, up;                       // per level transition
  std::vector<float> mean, stddev;                      // normalisation per feature
  bool relative = false;                                // relative input (see torch_net.h)
  std::vector<float> relative_std;
  float max_correction = 0.0f;  // ModelInfo::max_correction
  bool pose_context = true;     // ModelInfo::pose_context
  std::vector<float> base;      // BaseSmoother (window x window); empty: the input itself
};

class FastNet {
 public:
  explicit FastNet(const Unet1dSpec& spec);
  // in, out: batch x window x features raw features (as DenoiserModel::Run).
  void Run(const float* in, int batch, float* out) const;
  // Whether the AVX2+FMA kernel is in use.
  static bool UsesAvx2();

 private:
  struct Conv {
    int in_padded = 0, out_padded = 0, kernel = 1, stride = 1;
    bool transpose = false;
    std::vector<float> b;     // (kernel * in_padded) x out_padded, or per tap in x out (transpose)
    std::vector<float> bias;  // out_padded
  };
  static Conv Prepare(const ConvSpec& spec);

  int features_ = 0, inputs_padded_ = 0, outputs_padded_ = 0, window_ = 0;
  bool relative_ = false;
  std::vector<int> widths_, blocks_, lengths_;
  std::vector<int> shape_;  // the scratch buffers' dimensions (see Run)
  Conv stem_, head_;
  std::vector<std::vector<Conv>> encoder_, decoder_;
  std::vector<Conv> down_, up_;
  std::vector<float> mean_, inv_std_, std_, relative_std_, inv_relative_std_;
  float max_correction_ = 0.0f;
  bool context_ = true;  // relative input with the window mean as context
  std::vector<float> base_;  // Unet1dSpec::base
};

}  // namespace mocap
