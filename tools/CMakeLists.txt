# One executable per tool; each is a thin CLI11 front end over lib/.
function(hpv_tool name)
  file(GLOB _src CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${name}/*.cpp)
  add_executable(${name} ${_src})
  target_link_libraries(${name} PRIVATE hpv hpv_cli CLI11::CLI11)
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
  set_property(GLOBAL APPEND PROPERTY HPV_TOOLS ${name})
endfunction()

file(GLOB HPV_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/common/*.cpp)
add_library(hpv_cli STATIC ${HPV_CLI_SOURCES})
target_include_directories(hpv_cli PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hpv_cli PUBLIC hpv CLI11::CLI11)

file(GLOB _tool_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(d IN LISTS _tool_dirs)
  get_filename_component(n ${d} NAME)
  # Developers: -DHPV_EXCLUDE_TOOLS="vdigen;simmat" leaves work-in-progress tools out.
  if(IS_DIRECTORY ${d} AND NOT n STREQUAL "common" AND EXISTS ${d}/main.cpp AND NOT n IN_LIST HPV_EXCLUDE_TOOLS)
    hpv_tool(${n})
  endif()
endforeach()

# render --distributed
if(HPV_HAVE_MPI AND TARGET render)
  target_link_libraries(render PRIVATE hpv_mpi)
endif()
