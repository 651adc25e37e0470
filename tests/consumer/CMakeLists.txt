# A project outside the kit that finds the installed package: what a user's CMakeLists.txt looks like.
cmake_minimum_required(VERSION 3.25)
project(freemo_consumer LANGUAGES CXX)
find_package(freemo 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE freemo::freemo)

# Without COMPONENTS the package defines every target (freemo::render where the kit has it and Cairo is found).
foreach(_t nn audio motion freemo)
  if(NOT TARGET freemo::${_t})
    message(FATAL_ERROR "find_package(freemo) did not define freemo::${_t}")
  endif()
endforeach()
if(EXISTS "${freemo_DIR}/freemoRenderTargets.cmake" AND Cairo_FOUND AND NOT TARGET freemo::render)
  message(FATAL_ERROR "find_package(freemo) did not define freemo::render")
endif()
