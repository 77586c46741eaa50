// How a tensor crosses from Python into the core, the same for every binding and backend.
//
// Python hands over a TensorArg (glc_slam/ops/_tensor_arg.py: address, shape, element type,
// device, contiguity) or None; a binding turns each into a typed pointer through one
// TensorChecker, which checks what the core cannot see from a pointer — shape, element type,
// device, contiguity — and throws std::invalid_argument (Python's ValueError) naming the
// argument. The core itself only ever sees plain pointers and sizes.
#pragma once

#include <cstdint>
#include <initializer_list>
#include <optional>
#include <string>
#include <vector>

namespace glc::bindings {

struct TensorArg {
  uintptr_t data = 0;
  std::vector<int64_t> shape;
  std::string dtype;  // "float32", "float64", "int32" or "uint8"
  int device = -1;    // -1: host memory; k >= 0: CUDA device k
  bool contiguous = false;

  int64_t Numel() const;
};

using MaybeTensor = std::optional<TensorArg>;

// The tensors of one call: all in host memory (CPU backend) or all on one CUDA device.
class TensorChecker {
 public:
  static constexpr int64_t kAny = -1;  // a dimension of any size
  enum class Backend { kCpu, kCuda };

  explicit TensorChecker(Backend backend) : backend_(backend) {}

  // The typed data pointer of a tensor that must be there, with this shape (kAny = any size).
  template <typename T>
  T* Required(const MaybeTensor& arg, const char* name, std::initializer_list<int64_t> shape);
  // The same for a tensor that may be absent (None): nullptr then.
  template <typename T>
  T* Optional(const MaybeTensor& arg, const char* name, std::initializer_list<int64_t> shape);
  // The data pointer of a uint8 scratch buffer of at least `bytes` bytes.
  void* Workspace(const MaybeTensor& arg, const char* name, size_t bytes);

 private:
  void Check(const TensorArg& arg, const char* name, const char* dtype,
             std::initializer_list<int64_t> shape);

  Backend backend_;
  int cuda_device_ = -1;  // the device of the first CUDA tensor checked
};

}  // namespace glc::bindings
