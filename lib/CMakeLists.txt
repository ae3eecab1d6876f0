# The core library: every algorithm lives here; tools are thin CLI front ends.
# Sources are collected per concept directory; a new file in one of them joins the build.
file(GLOB HPV_CORE_SOURCES CONFIGURE_DEPENDS core/*.cpp)
file(GLOB HPV_IO_SOURCES CONFIGURE_DEPENDS io/*.cpp)
file(GLOB HPV_RENDER_SOURCES CONFIGURE_DEPENDS render/*.cpp)
file(GLOB HPV_SYNTH_SOURCES CONFIGURE_DEPENDS synthetic/*.cpp)
file(GLOB HPV_LEAP_SOURCES CONFIGURE_DEPENDS leap/*.cpp)
# One directory per tool's algorithms.
file(GLOB HPV_TOOL_SOURCES CONFIGURE_DEPENDS simmat/*.cpp lccvd/*.cpp vdi/*.cpp ldimesh/*.cpp distributed/*.cpp)
# Developers: -DHPV_EXCLUDE_DIRS="vdi;simmat" builds without those directories (work in progress).
foreach(_dir IN LISTS HPV_EXCLUDE_DIRS)
  list(FILTER HPV_TOOL_SOURCES EXCLUDE REGEX "/${_dir}/")
endforeach()
# Files that need an optional library are named *_vdb.cpp, *_oiio.cpp, *_nifti.cpp (in io/ and
# ldimesh/) and are left out (and replaced by a *_missing stub that names the library) when it
# is absent.
foreach(opt vdb oiio nifti)
  list(FILTER HPV_IO_SOURCES EXCLUDE REGEX "_${opt}(_missing)?\\.cpp$")
  list(FILTER HPV_TOOL_SOURCES EXCLUDE REGEX "_${opt}(_missing)?\\.cpp$")
endforeach()

add_library(hpv STATIC ${HPV_CORE_SOURCES} ${HPV_IO_SOURCES} ${HPV_RENDER_SOURCES} ${HPV_SYNTH_SOURCES}
            ${HPV_TOOL_SOURCES}
            ${HPV_LEAP_SOURCES})
target_include_directories(hpv PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(hpv PUBLIC HPV_VERSION="${PROJECT_VERSION}")
target_link_libraries(hpv PUBLIC OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json
                      ZLIB::ZLIB BZip2::BZip2 Threads::Threads)
target_include_directories(hpv PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(hpv PUBLIC ${HDF5_LIBRARIES} ${HDF5_HL_LIBRARIES})
target_compile_definitions(hpv PUBLIC ${HDF5_DEFINITIONS})

macro(hpv_optional_sources flag suffix)
  if(${flag})
    file(GLOB _src CONFIGURE_DEPENDS io/*_${suffix}.cpp ldimesh/*_${suffix}.cpp)
  else()
    file(GLOB _src CONFIGURE_DEPENDS io/*_${suffix}_missing.cpp ldimesh/*_${suffix}_missing.cpp)
  endif()
  target_sources(hpv PRIVATE ${_src})
endmacro()
hpv_optional_sources(HPV_HAVE_OPENVDB vdb)
hpv_optional_sources(HPV_HAVE_OIIO oiio)
hpv_optional_sources(HPV_HAVE_NIFTI nifti)
if(HPV_HAVE_OPENVDB)
  target_link_libraries(hpv PRIVATE OpenVDB::openvdb)
  target_compile_definitions(hpv PUBLIC HPV_HAVE_OPENVDB=1)
endif()
if(HPV_HAVE_OIIO)
  target_link_libraries(hpv PRIVATE OpenImageIO::OpenImageIO)
  target_compile_definitions(hpv PUBLIC HPV_HAVE_OIIO=1)
endif()
if(HPV_HAVE_NIFTI)
  target_link_libraries(hpv PRIVATE hpv_nifti)
  target_compile_definitions(hpv PUBLIC HPV_HAVE_NIFTI=1)
endif()

# CUDA kernels: plain C++ interfaces in cuda/*.h, kernels in cuda/*.cu (no OpenVDB/OIIO headers).
# cuda/*_cuda.cpp are host-side drivers built only with CUDA; cuda/*_nocuda.cpp replace them
# otherwise (they throw an error saying the build has no CUDA).
if(HPV_HAVE_CUDA)
  file(GLOB HPV_CUDA_SOURCES CONFIGURE_DEPENDS cuda/*.cu)
  add_library(hpv_cuda STATIC ${HPV_CUDA_SOURCES})
  target_include_directories(hpv_cuda PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  set_target_properties(hpv_cuda PROPERTIES CUDA_SEPARABLE_COMPILATION OFF CUDA_RUNTIME_LIBRARY Static)
  target_compile_options(hpv_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:--expt-relaxed-constexpr -lineinfo>)
  target_link_libraries(hpv_cuda PUBLIC CUDA::cudart_static)
  # The VDI march picks a generating pixel cell by comparing projected coordinates with cell
  # boundaries; new rays through the generating eye can lie exactly on a boundary, and a fused
  # multiply-add there picks the other cell than the CPU twin (measured on the H100: RMSE 0.024
  # against the CPU at the generating direction with another image size). Without contraction
  # the kernel does the same IEEE arithmetic as the CPU build (x86-64 baseline, no FMA).
  # The splat kernel clips against the same boundaries, for the same reason.
  set_source_files_properties(cuda/vdi_kernel.cu cuda/vdi_splat_kernel.cu PROPERTIES COMPILE_OPTIONS "--fmad=false")
  # The lccvd exchange decides on sums of projections against a threshold; a contracted
  # multiply-add can flip a near-tied decision and the run then ends in another local optimum
  # (as another seed would). Without contraction the kernel does the host's IEEE arithmetic, so
  # the GPU reproduces the host-slot twin (tests GpuLccvd.*).
  set_source_files_properties(cuda/lccvd_kernel.cu PROPERTIES COMPILE_OPTIONS "--fmad=false")
  # The distributed renderer's brick kernel decides which brick owns a sample as the CPU does
  # (cuda/brick_kernel.cu).
  set_source_files_properties(cuda/brick_kernel.cu PROPERTIES COMPILE_OPTIONS "--fmad=false")
  target_link_libraries(hpv PUBLIC hpv_cuda)
  target_compile_definitions(hpv PUBLIC HPV_HAVE_CUDA=1)
  file(GLOB HPV_CUDA_HOST CONFIGURE_DEPENDS cuda/*_cuda.cpp)
  target_sources(hpv PRIVATE ${HPV_CUDA_HOST})
else()
  file(GLOB HPV_CUDA_STUBS CONFIGURE_DEPENDS cuda/*_nocuda.cpp)
  target_sources(hpv PRIVATE ${HPV_CUDA_STUBS})
endif()

# The distributed renderer's MPI layer (distributed/mpi/*.cpp): its own library, so that only
# the render tool links MPI; the MPI-free parts (bricks, schedule, compositing) are in hpv.
if(HPV_HAVE_MPI)
  file(GLOB HPV_MPI_SOURCES CONFIGURE_DEPENDS distributed/mpi/*.cpp)
  add_library(hpv_mpi STATIC ${HPV_MPI_SOURCES})
  target_link_libraries(hpv_mpi PUBLIC hpv MPI::MPI_CXX)
  target_compile_definitions(hpv_mpi PUBLIC HPV_HAVE_MPI=1)
endif()
