cmake_minimum_required(VERSION 3.24)
project(hpvkit VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
# Release: -O3 without -ffast-math, so that results stay reproducible and IEEE-exact.
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_CUDA_FLAGS_RELEASE "-O3 -DNDEBUG")
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>)

set(HPV_CUDA AUTO CACHE STRING "Build the CUDA paths: AUTO, ON or OFF")
set_property(CACHE HPV_CUDA PROPERTY STRINGS AUTO ON OFF)
set(HPV_OPENVDB AUTO CACHE STRING "OpenVDB (+NanoVDB) support: AUTO, ON or OFF")
set(HPV_OIIO AUTO CACHE STRING "OpenImageIO support (PNG/EXR/TIFF/JPEG): AUTO, ON or OFF")
set(HPV_NIFTI AUTO CACHE STRING "NIfTI reader (nifticlib): AUTO, ON or OFF")
option(HPV_TESTS "Build the tests" ON)
set(HPV_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Directory of the shared real data sets")

# ---------------------------------------------------------------- required
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(ZLIB REQUIRED)
find_package(BZip2 REQUIRED)  # lccvd: .bz2 particle dumps
find_package(HDF5 REQUIRED COMPONENTS C CXX HL)
find_package(nlohmann_json 3.2 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(Threads REQUIRED)

# ---------------------------------------------------------------- optional
include(cmake/Optional.cmake)

add_subdirectory(lib)
add_subdirectory(tools)
if(HPV_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()

message(STATUS "")
message(STATUS "hpvkit ${PROJECT_VERSION} configuration summary")
message(STATUS "  build type   : ${CMAKE_BUILD_TYPE}")
message(STATUS "  CUDA         : ${HPV_HAVE_CUDA} ${HPV_CUDA_DETAIL}")
message(STATUS "  OpenVDB      : ${HPV_HAVE_OPENVDB} ${HPV_OPENVDB_DETAIL}")
message(STATUS "  OpenImageIO  : ${HPV_HAVE_OIIO} ${HPV_OIIO_DETAIL}")
message(STATUS "  NIfTI        : ${HPV_HAVE_NIFTI} ${HPV_NIFTI_DETAIL}")
message(STATUS "  HDF5         : ${HDF5_VERSION}")
message(STATUS "  data dir     : ${HPV_DATA_DIR}")
message(STATUS "")
