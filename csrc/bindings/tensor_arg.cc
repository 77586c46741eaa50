#include "bindings/tensor_arg.h"

#include <sstream>
#include <type_traits>

#include "common/check.h"

namespace glc::bindings {

int64_t TensorArg::Numel() const {
  int64_t n = 1;
  for (const int64_t d : shape) n *= d;
  return n;
}

namespace {

// "(2, 3)", "(3,)", "()"; TensorChecker::kAny prints as "any".
std::string FormatShape(const std::vector<int64_t>& shape) {
  std::ostringstream out;
  out << "(";
  for (size_t k = 0; k < shape.size(); ++k) {
    out << (k ? ", " : "");
    if (shape[k] == TensorChecker::kAny)
      out << "any";
    else
      out << shape[k];
  }
  out << (shape.size() == 1 ? ",)" : ")");
  return out.str();
}

template <typename T>
const char* DtypeName() {
  using Element = std::remove_const_t<T>;
  if constexpr (std::is_same_v<Element, float>) return "float32";
  if constexpr (std::is_same_v<Element, double>) return "float64";
  if constexpr (std::is_same_v<Element, int32_t>) return "int32";
  if constexpr (std::is_same_v<Element, uint8_t>) return "uint8";
}

}  // namespace

void TensorChecker::Check(const TensorArg& arg, const char* name, const char* dtype,
                          std::initializer_list<int64_t> shape) {
  GLC_CHECK_ARG(arg.dtype == dtype, name, " must be ", dtype, ", got ", arg.dtype);
  bool same = arg.shape.size() == shape.size();
  size_t k = 0;
  for (const int64_t want : shape) {
    if (!same) break;
    same = want == kAny || arg.shape[k] == want;
    ++k;
  }
  GLC_CHECK_ARG(same, name, " must have shape ", FormatShape(std::vector<int64_t>(shape)), ", got ",
                FormatShape(arg.shape));
  GLC_CHECK_ARG(arg.contiguous, name, " must be contiguous");
  if (backend_ == Backend::kCpu) {
    GLC_CHECK_ARG(arg.device == -1, name, " must be in host memory for the CPU backend, got ",
                  "CUDA device ", arg.device);
  } else {
    GLC_CHECK_ARG(arg.device >= 0, name, " must be on a CUDA device for the CUDA backend");
    if (cuda_device_ < 0) cuda_device_ = arg.device;
    GLC_CHECK_ARG(arg.device == cuda_device_, name, " is on CUDA device ", arg.device,
                  ", the other arguments on ", cuda_device_);
  }
  GLC_CHECK_ARG(arg.data != 0 || arg.Numel() == 0, name, " has no data");
}

template <typename T>
T* TensorChecker::Required(const MaybeTensor& arg, const char* name,
                           std::initializer_list<int64_t> shape) {
  GLC_CHECK_ARG(arg.has_value(), name, " is required");
  Check(*arg, name, DtypeName<T>(), shape);
  return reinterpret_cast<T*>(arg->data);
}

template <typename T>
T* TensorChecker::Optional(const MaybeTensor& arg, const char* name,
                           std::initializer_list<int64_t> shape) {
  if (!arg.has_value()) return nullptr;
  return Required<T>(arg, name, shape);
}

void* TensorChecker::Workspace(const MaybeTensor& arg, const char* name, size_t bytes) {
  uint8_t* data = Required<uint8_t>(arg, name, {kAny});
  GLC_CHECK_ARG(static_cast<size_t>(arg->Numel()) >= bytes, name, " must hold at least ", bytes,
                " bytes, got ", arg->Numel());
  return data;
}

template float* TensorChecker::Required<float>(const MaybeTensor&, const char*,
                                               std::initializer_list<int64_t>);
template const float* TensorChecker::Required<const float>(const MaybeTensor&, const char*,
                                                           std::initializer_list<int64_t>);
template double* TensorChecker::Required<double>(const MaybeTensor&, const char*,
                                                 std::initializer_list<int64_t>);
template int32_t* TensorChecker::Required<int32_t>(const MaybeTensor&, const char*,
                                                   std::initializer_list<int64_t>);
template const double* TensorChecker::Required<const double>(const MaybeTensor&, const char*,
                                                             std::initializer_list<int64_t>);
template const int32_t* TensorChecker::Required<const int32_t>(const MaybeTensor&, const char*,
                                                               std::initializer_list<int64_t>);
template float* TensorChecker::Optional<float>(const MaybeTensor&, const char*,
                                               std::initializer_list<int64_t>);
template const float* TensorChecker::Optional<const float>(const MaybeTensor&, const char*,
                                                           std::initializer_list<int64_t>);
template int32_t* TensorChecker::Optional<int32_t>(const MaybeTensor&, const char*,
                                                   std::initializer_list<int64_t>);

}  // namespace glc::bindings
