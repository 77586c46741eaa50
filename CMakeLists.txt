cmake_minimum_required(VERSION 3.24)

if(DEFINED SKBUILD_PROJECT_VERSION)
  set(GLC_VERSION ${SKBUILD_PROJECT_VERSION})
else()
  set(GLC_VERSION 0.1.0)
endif()
project(glc_slam VERSION ${GLC_VERSION} LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

set(GLC_WITH_CUDA "AUTO" CACHE STRING "Build the CUDA backend: AUTO (when nvcc is found), ON, OFF")
set_property(CACHE GLC_WITH_CUDA PROPERTY STRINGS AUTO ON OFF)
option(GLC_BUILD_TESTS "Build the C++ tests (GoogleTest, run with ctest)" OFF)

# --- dependencies: third_party/dependencies.cmake (system packages, version pins) ---
include(third_party/dependencies.cmake)

# --- CUDA ---
set(GLC_HAS_CUDA OFF)
if(NOT GLC_WITH_CUDA STREQUAL "OFF")
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
      # Explicit list (not "native") so that machines without a GPU (CI) compile it too.
      set(CMAKE_CUDA_ARCHITECTURES "80;86;89;90")
    endif()
    enable_language(CUDA)
    find_package(CUDAToolkit REQUIRED)
    set(CMAKE_CUDA_STANDARD 17)
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    set(GLC_HAS_CUDA ON)
  elseif(GLC_WITH_CUDA STREQUAL "ON")
    message(FATAL_ERROR "GLC_WITH_CUDA=ON but no CUDA compiler was found")
  else()
    message(STATUS "glc_slam: no CUDA compiler found; building the CPU backend only")
  endif()
endif()
message(STATUS "glc_slam ${GLC_VERSION}: CUDA backend ${GLC_HAS_CUDA} ${CMAKE_CUDA_ARCHITECTURES}")

# --- core library: no Python, no libtorch ---
add_library(glc_core STATIC
  csrc/common/build_info.cc
  csrc/raster/validate.cc
  csrc/raster/cpu/binning_cpu.cc
  csrc/raster/cpu/forward_cpu.cc
  csrc/raster/cpu/backward_cpu.cc
  csrc/raster/cpu/stats_cpu.cc
  csrc/loss/cpu/tracking_loss_cpu.cc
  csrc/loss/cpu/mapping_loss_cpu.cc
  csrc/align/align.cc
  csrc/align/cpu/align_cpu.cc
  csrc/align/pyramid.cc
  csrc/align/cpu/pyramid_cpu.cc
  csrc/posegraph/pose_graph.cc
  csrc/pose/pose_adam.cc
  csrc/mesh/mesh_depth.cc
)
target_include_directories(glc_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/csrc)
target_link_libraries(glc_core PUBLIC Eigen3::Eigen Ceres::ceres)
target_link_libraries(glc_core PUBLIC Threads::Threads)
target_compile_definitions(glc_core PRIVATE GLC_VERSION="${GLC_VERSION}")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(glc_core PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra>)
endif()
if(GLC_HAS_CUDA)
  target_sources(glc_core PRIVATE
    csrc/common/cuda_info.cu
    csrc/raster/cuda/binning.cu
    csrc/raster/cuda/forward.cu
    csrc/raster/cuda/backward.cu
    csrc/raster/cuda/stats.cu
    csrc/loss/cuda/tracking_loss.cu
    csrc/loss/cuda/mapping_loss.cu
    csrc/align/cuda/align.cu
    csrc/align/cuda/pyramid.cu
    csrc/pose/cuda/pose_adam.cu
  )
  # Exact IEEE multiply-add ordering (no FMA contraction) keeps the CUDA results within float
  # rounding of the CPU reference, which the parity tests check.
  target_compile_options(glc_core PRIVATE
    $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr --fmad=false -lineinfo>)
  target_link_libraries(glc_core PUBLIC CUDA::cudart_static)
  target_compile_definitions(glc_core PUBLIC GLC_WITH_CUDA=1)
  string(REPLACE ";" "," GLC_CUDA_ARCH_LIST "${CMAKE_CUDA_ARCHITECTURES}")
  target_compile_definitions(glc_core PRIVATE GLC_CUDA_ARCHITECTURES="${GLC_CUDA_ARCH_LIST}")
  set_target_properties(glc_core PROPERTIES CUDA_SEPARABLE_COMPILATION OFF)
else()
  target_compile_definitions(glc_core PUBLIC GLC_WITH_CUDA=0)
endif()

# --- Python module glc_slam._core ---
if(SKBUILD)
  pybind11_add_module(_core
    csrc/bindings/module.cc
    csrc/bindings/tensor_arg.cc
    csrc/bindings/raster_args.cc
    csrc/bindings/loss_args.cc
    csrc/bindings/align_args.cc
    csrc/bindings/pose_args.cc
    csrc/bindings/bind_tensor_arg.cc
    csrc/bindings/bind_build_info.cc
    csrc/bindings/bind_raster.cc
    csrc/bindings/bind_posegraph.cc
    csrc/bindings/bind_loss.cc
    csrc/bindings/bind_align.cc
    csrc/bindings/bind_pose.cc
    csrc/bindings/bind_mesh.cc
  )
  if(GLC_HAS_CUDA)
    target_sources(_core PRIVATE csrc/bindings/bind_raster_cuda.cc csrc/bindings/bind_loss_cuda.cc
                                csrc/bindings/bind_align_cuda.cc csrc/bindings/bind_pose_cuda.cc)
  endif()
  target_link_libraries(_core PRIVATE glc_core)
  install(TARGETS _core LIBRARY DESTINATION glc_slam)
  # The YAML configs travel inside the package, so that `glc-slam run` finds them anywhere.
  install(DIRECTORY configs/ DESTINATION glc_slam/configs)
endif()

# --- C++ tests ---
if(GLC_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
  function(glc_add_test name)
    add_executable(${name} ${ARGN})
    target_link_libraries(${name} PRIVATE glc_core GTest::gtest GTest::gtest_main)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60)
  endfunction()
  glc_add_test(raster_math_test tests/cpp/raster_math_test.cc)
  glc_add_test(raster_cpu_test tests/cpp/raster_cpu_test.cc)
  glc_add_test(raster_binning_test tests/cpp/raster_binning_test.cc)
  glc_add_test(pose_graph_test tests/cpp/pose_graph_test.cc)
  glc_add_test(tracking_loss_cpu_test tests/cpp/tracking_loss_cpu_test.cc)
  glc_add_test(align_test tests/cpp/align_test.cc)
  glc_add_test(pose_adam_test tests/cpp/pose_adam_test.cc)
  glc_add_test(mesh_depth_test tests/cpp/mesh_depth_test.cc)
endif()
