# A project outside the scan2mesh tree that uses an installed scan2mesh through its CMake package.
cmake_minimum_required(VERSION 3.18)
project(scan2mesh_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(scan2mesh 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE scan2mesh::s2m_preprocess)
