# A consumer of an installed voxdag that asks for the PNG writer alone (issue 17 §4: one PNG
# writer, in a component of its own): it needs libpng and core, and no codec or mesh library.
cmake_minimum_required(VERSION 3.25)
project(voxdag_png_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(voxdag REQUIRED COMPONENTS png)
foreach(t PkgConfig::IMAGE_CODECS PkgConfig::HTTPLIB assimp::assimp meshoptimizer::meshoptimizer
          spdlog::spdlog)
  if(TARGET ${t})
    message(FATAL_ERROR "find_package(voxdag COMPONENTS png) brought ${t}")
  endif()
endforeach()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE voxdag::png)
