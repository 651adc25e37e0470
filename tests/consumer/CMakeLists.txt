# A project outside the kit that finds the installed package: what a user's CMakeLists.txt looks like.
cmake_minimum_required(VERSION 3.25)
project(freemo_consumer LANGUAGES CXX)
find_package(freemo 0.1 CONFIG REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE freemo::freemo)
