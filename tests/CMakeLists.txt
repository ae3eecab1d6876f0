# One GoogleTest executable for the whole suite; every tests/test_*.cpp joins it.
file(GLOB HPV_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/support/*.cpp)
add_executable(hpv_tests ${HPV_TEST_SOURCES})
target_link_libraries(hpv_tests PRIVATE hpv GTest::gtest GTest::gtest_main)
target_include_directories(hpv_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(hpv_tests PRIVATE
  HPV_TEST_DATA_DIR="${HPV_DATA_DIR}"
  HPV_GOLDEN_DIR="${CMAKE_CURRENT_SOURCE_DIR}/golden"
  HPV_BIN_DIR="${CMAKE_BINARY_DIR}/bin")
# Tools are exercised as subprocesses (exit codes, messages): build every tool first.
get_property(_hpv_tools GLOBAL PROPERTY HPV_TOOLS)
add_dependencies(hpv_tests ${_hpv_tools})
include(GoogleTest)
gtest_discover_tests(hpv_tests DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
# render --distributed runs under mpirun (tests/test_distributed_cli.cpp skips without MPI).
if(HPV_HAVE_MPI)
  target_compile_definitions(hpv_tests PRIVATE HPV_TEST_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
