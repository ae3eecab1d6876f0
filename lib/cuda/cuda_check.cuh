// Shared by the .cu files: checked CUDA runtime calls and an RAII CUDA event.
#pragma once
#include <cuda_runtime.h>

#include <cstring>
#include <string>

#include "core/error.h"

namespace hpv::gpu {

inline const char* short_path(const char* file) {
  const char* p = std::strstr(file, "lib/cuda/");
  return p ? p : file;
}

// Checks a CUDA runtime call; on failure clears the (non-sticky) error state and throws
// hpv::Error "CUDA error at lib/cuda/FILE:LINE in CALL: MESSAGE (NAME)".
inline void check_cuda(cudaError_t e, const char* call, const char* file, int line) {
  if (e == cudaSuccess) return;
  cudaGetLastError();  // reset so that a later cudaGetLastError() does not report this again
  throw Error(std::string("CUDA error at ") + short_path(file) + ":" + std::to_string(line) + " in " + call +
              ": " + cudaGetErrorString(e) + " (" + cudaGetErrorName(e) + ")");
}

struct CudaEvent {
  cudaEvent_t e = nullptr;
  CudaEvent() { check_cuda(cudaEventCreate(&e), "cudaEventCreate", __FILE__, __LINE__); }
  ~CudaEvent() {
    if (e) cudaEventDestroy(e);
  }
  CudaEvent(const CudaEvent&) = delete;
  CudaEvent& operator=(const CudaEvent&) = delete;
};

}  // namespace hpv::gpu

#define HPV_CUDA_CHECK(call) ::hpv::gpu::check_cuda((call), #call, __FILE__, __LINE__)
